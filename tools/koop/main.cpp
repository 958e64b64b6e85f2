// The `koop` command line: one binary, one subcommand per job. Bad input is one line on stderr and exit 2.

#include <iostream>
#include <new>

#include "koop/core/abi_config.hpp"
#include "koop/core/atomic_file.hpp"
#include "koop/core/error.hpp"
#include "koop/core/memory.hpp"
#include "tools/koop/commands.hpp"

int main(int argc, char** argv) {
  koop::keep_freed_memory();
  koop::remove_temp_files_on_stop_signals();  // train and sweep replace these with their own graceful stops
  CLI::App app{"koop: learn Koopman policies (a matrix autodiff tape, Koopman-LQR, PPO, environments)", "koop"};
  app.require_subcommand(1, 1);
  app.set_version_flag("--version", "koop " KOOP_VERSION);
  koop::cli::Runner run;
  koop::cli::add_train(app, run);
  koop::cli::add_eval(app, run);
  koop::cli::add_gradcheck(app, run);
  koop::cli::add_bench(app, run);
  koop::cli::add_plot(app, run);
  koop::cli::add_render(app, run);
  koop::cli::add_sweep(app, run);
  koop::cli::add_envcheck(app, run);
  koop::cli::add_export(app, run);
  koop::cli::add_imitate(app, run);
  koop::cli::add_cost_to_go(app, run);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    std::cerr << "koop: " << e.what() << " (koop --help lists the commands)\n";
    return 2;
  }
  try {
    return run ? run() : 2;
  } catch (const koop::Error& e) {
    std::cerr << "koop: " << e.what() << "\n";
    return 2;
  } catch (const std::bad_alloc&) {
    std::cerr << "koop: out of memory (the settings ask for more than this machine can allocate)\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "koop: internal error: " << e.what() << "\n";
    return 1;
  }
}
