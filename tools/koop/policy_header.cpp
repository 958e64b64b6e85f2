#include "tools/koop/policy_header.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <limits>
#include <string_view>

#include <fmt/format.h>

#include "koop/core/error.hpp"

namespace koop::cli {

namespace {

constexpr std::size_t kLineWidth = 118;

/// A number as a C++ literal that reads back as exactly the value the header's scalar type holds.
std::string literal(double v, bool single) {
  if (std::isnan(v)) throw Error("the policy holds a NaN, which no header can act on");
  if (std::isinf(v)) return v > 0 ? "kInfinity" : "-kInfinity";
  if (!single) {
    std::string s = fmt::format("{:.17g}", v);
    double back = 0;
    std::from_chars(s.data(), s.data() + s.size(), back);
    if (back != v) throw Error(fmt::format("internal error: {} does not print back exactly ({})", v, s));
    return s;
  }
  const auto f = static_cast<float>(v);
  if (std::isinf(f)) throw Error(fmt::format("{} does not fit in a float: export it without --float", v));
  std::string s = fmt::format("{}", f);  // the shortest digits that read back as this float
  float back = 0;
  std::from_chars(s.data(), s.data() + s.size(), back);
  if (back != f) throw Error(fmt::format("internal error: {} does not print back exactly ({})", f, s));
  if (s.find_first_of(".e") == std::string::npos) s += ".0";  // "1f" is not a literal, "1.0f" is
  return s + "f";
}

/// Characters safe inside a // comment or a string literal: a newline in a path would end the comment early.
std::string printable(const std::string& s) {
  std::string out;
  for (char c : s) out += (c >= 0x20 && c < 0x7f && c != '"' && c != '\\') ? c : '?';
  return out;
}

/// `items` separated by ", " and wrapped at the line width, the first line starting with `indent` and the
/// others with `indent` + `more`.
std::string wrapped(const std::vector<std::string>& items, const std::string& indent, const std::string& more = "") {
  std::string out, line = indent;
  bool line_empty = true;
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::string item = items[i] + (i + 1 < items.size() ? "," : "");
    if (!line_empty && line.size() + 1 + item.size() > kLineWidth) {
      out += line + "\n";
      line = indent + more;
      line_empty = true;
    }
    line += (line_empty ? "" : " ") + item;
    line_empty = false;
  }
  return out + line + "\n";
}

/// Wraps plain prose into // comment lines.
std::string comment(const std::string& text, const std::string& indent) {
  std::string out, line;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find(' ', start);
    if (end == std::string::npos) end = text.size();
    const std::string word = text.substr(start, end - start);
    if (!line.empty() && indent.size() + 3 + line.size() + 1 + word.size() > kLineWidth) {
      out += indent + "// " + line + "\n";
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
    start = end + 1;
  }
  return out + indent + "// " + line + "\n";
}

/// Builds the header's text piece by piece.
class HeaderWriter {
 public:
  HeaderWriter(const ExportedPolicy& p, const HeaderOptions& o) : p_(p), single_(o.single_precision) {}

  /// A 1-D array member: `static constexpr Scalar name[size] = {...};`.
  void array_1d(const std::string& name, const std::string& size, const std::vector<double>& values) {
    std::vector<std::string> items;
    for (double v : values) items.push_back(literal(v, single_));
    const std::string head = fmt::format("  static constexpr Scalar {}[{}] = {{", name, size);
    const std::string one_line = wrapped(items, "");
    if (head.size() + one_line.size() + 1 <= kLineWidth && one_line.find('\n') + 1 == one_line.size())
      text_ += head + one_line.substr(0, one_line.size() - 1) + "};\n";
    else
      text_ += head + "\n" + wrapped(items, "      ") + "  };\n";
  }

  /// A 2-D array member, one braced row per output: `static constexpr Scalar name[rows][cols]`.
  void array_2d(const std::string& name, const std::string& rows, const std::string& cols, int r, int c,
              const std::vector<double>& values) {
    text_ += fmt::format("  static constexpr Scalar {}[{}][{}] = {{\n", name, rows, cols);
    for (int i = 0; i < r; ++i) {
      std::vector<std::string> items;
      for (int j = 0; j < c; ++j) items.push_back(literal(values[static_cast<std::size_t>(i * c + j)], single_));
      items.front() = "{" + items.front();
      items.back() += "},";
      text_ += wrapped(items, "      ", " ");
    }
    text_ += "  };\n";
  }

  /// A network's arrays, layer by layer.
  void network_arrays(const ExportNetwork& net) {
    std::string widths = std::to_string(net.layers.front().in);
    for (const ExportLayer& l : net.layers) widths += " -> " + std::to_string(l.out);
    text_ += fmt::format("\n  // ----- {}: {} ({}); weights [output][input]\n", net.name, net.role, widths);
    for (std::size_t l = 0; l < net.layers.size(); ++l) {
      const ExportLayer& layer = net.layers[l];
      array_2d(fmt::format("{}_{}_weight", net.name, l), std::to_string(layer.out), std::to_string(layer.in), layer.out,
             layer.in, layer.weight);
      array_1d(fmt::format("{}_{}_bias", net.name, l), std::to_string(layer.out), layer.bias);
    }
  }

  /// The statements that run a network on `input`; returns the name of the array holding its output.
  std::string network_forward(const ExportNetwork& net, const std::string& input) {
    std::string in = input;
    for (std::size_t l = 0; l < net.layers.size(); ++l) {
      const ExportLayer& layer = net.layers[l];
      const std::string out = fmt::format("{}_h{}", net.name, l);
      text_ += fmt::format("    // {} layer {}: {} -> {}, then {}\n", net.name, l, layer.in, layer.out, layer.activation);
      text_ += fmt::format("    Scalar {}[{}];\n", out, layer.out);
      text_ += fmt::format("    dense({0}_{1}_weight, {0}_{1}_bias, {2}, {3});\n", net.name, l, in, out);
      const std::string f = activation_expression(layer.activation);
      if (!f.empty()) text_ += fmt::format("    for (Scalar& v : {}) v = {};\n", out, f);
      in = out;
    }
    return in;
  }

  /// The whole header, in namespace `ns`.
  std::string text(const std::string& ns);

 private:
  /// The activation as an expression of `v`, or "" for identity.
  static std::string activation_expression(const std::string& name) {
    // The formulas of nn::activate_in_place, so both sides compute the same function.
    if (name == "identity") return "";
    if (name == "tanh") return "std::tanh(v)";
    if (name == "relu") return "v > Scalar(0) ? v : Scalar(0)";
    if (name == "elu") return "v > Scalar(0) ? v : std::exp(v) - Scalar(1)";
    if (name == "sigmoid") return "Scalar(1) / (Scalar(1) + std::exp(-v))";
    if (name == "softplus") return "(v > Scalar(0) ? v : Scalar(0)) + std::log1p(std::exp(-std::abs(v)))";
    throw Error(fmt::format("internal error: no header form for activation '{}'", name));
  }

  /// The paragraph that opens the header.
  std::string intro() const;
  /// The statements of act().
  void body();

  const ExportedPolicy& p_;
  bool single_;
  std::string text_;
};

std::string HeaderWriter::intro() const {
  const std::string what =
      p_.kind == "mlp" ? "the MLP actor's output"
                       : "u = k0 - K0 phi(x), with phi the learned observable and K0, k0 the first gain and offset of "
                         "the Riccati solution koop caches after each update" +
                             std::string(p_.residual ? ", plus the residual MLP's output" : "");
  const std::string squash =
      p_.squashed ? ", squashed into the env's bounds as SAC's deterministic action: squash_low + (tanh(u) + 1) "
                    "squash_half_range"
                  : "";
  return fmt::format(
      "The {} {} policy of {} (koop {}), exported by `koop export` as a standalone C++17 header (standard library "
      "only). act(obs, action) computes the deterministic action `koop eval --deterministic` takes: it reads one raw "
      "observation as the env returns it (kObsDim = {} values), {}, and writes the mean action (kActDim = {} values): "
      "{}{}. The action is returned BEFORE the env's clipping, exactly as koop eval passes it to env.step; "
      "clip_action(action) then applies the clipping env.step does, into [action_low, action_high], and gives what "
      "the env applies. {} arithmetic; no heap, no exceptions, no state: safe to call from a real-time loop. "
      "Observations must be finite (koop eval refuses others). Generated file: export again rather than edit.",
      printable(p_.env), p_.kind, printable(p_.checkpoint), p_.version, p_.obs_dim,
      p_.normalize_obs ? "normalises it with the training run's frozen statistics"
                       : "uses it as it is (the run trained without observation normalisation)",
      p_.act_dim, what, squash,
      single_ ? "Single-precision (float) weights and" : "Double-precision weights (koop's float32 values, exact) and");
}

void HeaderWriter::body() {
  text_ += "    // the observation the networks see: ";
  const std::string x = p_.normalize_obs ? "x" : "obs";
  if (p_.normalize_obs) {
    text_ += "clamp((obs - mean) / sqrt(var + epsilon), -clip, clip)\n    Scalar x[kObsDim];\n";
    text_ += "    for (int i = 0; i < kObsDim; ++i) {\n";
    text_ += "      const Scalar z = (obs[i] - obs_mean[i]) * (Scalar(1) / std::sqrt(obs_var[i] + obs_var_epsilon));\n";
    text_ += "      x[i] = z < -obs_clip ? -obs_clip : z > obs_clip ? obs_clip : z;\n    }\n";
  } else {
    text_ += "the raw observation (no normalisation)\n";
  }
  const std::string z = network_forward(p_.network, x);
  if (!p_.koopman) {
    text_ += "    // the action is the network's output\n";
    text_ += fmt::format("    for (int i = 0; i < kActDim; ++i) action[i] = {}[i];\n", z);
  } else {
    text_ += "    // the LQR feedback of the cached Riccati solution: u = k0 - K0 phi(x)\n";
    text_ += "    for (int i = 0; i < kActDim; ++i) {\n      Scalar feedback = 0;\n";
    text_ += fmt::format("      for (int j = 0; j < kLatentDim; ++j) feedback += lqr_K0[i][j] * {}[j];\n", z);
    text_ += "      action[i] = lqr_k0[i] - feedback;\n    }\n";
    if (p_.residual) {
      const std::string r = network_forward(*p_.residual, x);
      text_ += "    // plus the residual MLP's correction\n";
      text_ += fmt::format("    for (int i = 0; i < kActDim; ++i) action[i] += {}[i];\n", r);
    }
  }
  if (p_.squashed) {
    text_ += "    // SAC's squash of the Gaussian mean into the bounds\n";
    text_ += "    for (int i = 0; i < kActDim; ++i)\n";
    text_ += "      action[i] = squash_low[i] + (std::tanh(action[i]) + Scalar(1)) * squash_half_range[i];\n";
  }
}

std::string HeaderWriter::text(const std::string& ns) {
  const std::string scalar = single_ ? "float" : "double";
  text_ = comment(intro(), "") + "\n#pragma once\n\n#include <cmath>\n#include <limits>\n\n";
  text_ += fmt::format("namespace {} {{\n\n", ns);
  text_ += "/// The policy's constants and its act(); every member is static, so there is nothing to construct.\n";
  text_ += "struct Policy {\n";
  text_ += fmt::format("  using Scalar = {};\n\n", scalar);
  text_ += fmt::format("  static constexpr const char* kEnvName = \"{}\";\n", printable(p_.env));
  text_ += fmt::format("  static constexpr const char* kPolicyKind = \"{}\";\n", p_.kind);
  text_ += fmt::format("  static constexpr int kObsDim = {};\n  static constexpr int kActDim = {};\n", p_.obs_dim, p_.act_dim);
  if (p_.koopman) text_ += fmt::format("  static constexpr int kLatentDim = {};\n", p_.latent_dim);
  text_ += "  static constexpr Scalar kInfinity = std::numeric_limits<Scalar>::infinity();\n";
  if (p_.normalize_obs) {
    text_ += "\n  // ----- the observation normaliser's statistics, frozen at the checkpoint\n";
    array_1d("obs_mean", "kObsDim", p_.obs_mean);
    array_1d("obs_var", "kObsDim", p_.obs_var);
    text_ += fmt::format("  static constexpr Scalar obs_var_epsilon = {};\n", literal(p_.obs_var_epsilon, single_));
    text_ += fmt::format("  static constexpr Scalar obs_clip = {};\n", literal(p_.obs_clip, single_));
  }
  text_ += "\n  // ----- the env's action bounds (env.step clips into them)\n";
  array_1d("action_low", "kActDim", p_.act_low);
  array_1d("action_high", "kActDim", p_.act_high);
  if (p_.squashed) {
    text_ += "\n  // ----- SAC's squash: tanh(u) from [-1, 1] onto [squash_low, squash_low + 2 squash_half_range]\n";
    array_1d("squash_low", "kActDim", p_.squash_low);
    array_1d("squash_half_range", "kActDim", p_.squash_half_range);
  }
  network_arrays(p_.network);
  if (p_.koopman) {
    text_ += "\n  // ----- the cached Riccati solution's first gain K0 [action][latent] and offset k0\n";
    array_2d("lqr_K0", "kActDim", "kLatentDim", p_.act_dim, p_.latent_dim, p_.gain_k0);
    array_1d("lqr_k0", "kActDim", p_.offset_k0);
  }
  if (p_.residual) network_arrays(*p_.residual);

  text_ += "\n  /// out = W in + b for one layer, W stored row per output.\n";
  text_ += "  template <int In, int Out>\n";
  text_ += "  static void dense(const Scalar (&weight)[Out][In], const Scalar (&bias)[Out], const Scalar* in,\n";
  text_ += "                    Scalar (&out)[Out]) noexcept {\n";
  text_ += "    for (int o = 0; o < Out; ++o) {\n      Scalar sum = bias[o];\n";
  text_ += "      for (int i = 0; i < In; ++i) sum += weight[o][i] * in[i];\n      out[o] = sum;\n    }\n  }\n\n";
  text_ += "  /// Writes the deterministic action for the raw observation `obs` (kObsDim values) into `action` (kActDim\n";
  text_ += "  /// values), before the env's clipping. Uses only the stack.\n";
  text_ += "  static void act(const Scalar* obs, Scalar* action) noexcept {\n";
  body();
  text_ += "  }\n\n";
  text_ += "  /// Clips `action` into [action_low, action_high] in place, as env.step does before applying it.\n";
  text_ += "  static void clip_action(Scalar* action) noexcept {\n";
  text_ += "    for (int i = 0; i < kActDim; ++i)\n";
  text_ += "      action[i] = action[i] < action_low[i] ? action_low[i] : action[i] > action_high[i] ? action_high[i] : "
           "action[i];\n  }\n};\n\n";
  text_ += "using Scalar = Policy::Scalar;\ninline constexpr int kObsDim = Policy::kObsDim;\n";
  text_ += "inline constexpr int kActDim = Policy::kActDim;\n\n";
  text_ += "/// The deterministic action for the raw observation `obs`, before the env's clipping (see Policy::act).\n";
  text_ += "inline void act(const Scalar* obs, Scalar* action) noexcept { Policy::act(obs, action); }\n";
  text_ += "/// Clips `action` into the env's bounds in place, as env.step does (see Policy::clip_action).\n";
  text_ += "inline void clip_action(Scalar* action) noexcept { Policy::clip_action(action); }\n\n";
  text_ += fmt::format("}}  // namespace {}\n", ns);
  return text_;
}

/// Whether `s` is a C++ keyword (or std, which a namespace must not reopen by accident).
bool is_keyword(const std::string& s) {
  static const char* const kKeywords[] = {
      "alignas", "alignof", "and", "and_eq", "asm", "auto", "bitand", "bitor", "bool", "break", "case", "catch",
      "char", "char8_t", "char16_t", "char32_t", "class", "compl", "concept", "const", "consteval", "constexpr",
      "constinit", "const_cast", "continue", "co_await", "co_return", "co_yield", "decltype", "default", "delete",
      "do", "double", "dynamic_cast", "else", "enum", "explicit", "export", "extern", "false", "float", "for",
      "friend", "goto", "if", "inline", "int", "long", "mutable", "namespace", "new", "noexcept", "not", "not_eq",
      "nullptr", "operator", "or", "or_eq", "private", "protected", "public", "register", "reinterpret_cast",
      "requires", "return", "short", "signed", "sizeof", "static", "static_assert", "static_cast", "struct",
      "switch", "template", "this", "thread_local", "throw", "true", "try", "typedef", "typeid", "typename", "union",
      "unsigned", "using", "virtual", "void", "volatile", "wchar_t", "while", "xor", "xor_eq", "std"};
  for (const char* k : kKeywords)
    if (s == k) return true;
  return false;
}

/// Whether `word` is one of the space-separated words of `list`.
bool one_of(const std::string& word, std::string_view list) {
  for (std::size_t at = 0; at < list.size();) {
    const std::size_t end = std::min(list.find(' ', at), list.size());
    if (list.substr(at, end - at) == word) return true;
    at = end + 1;
  }
  return false;
}

/// Whether `s` is, or is by convention, an object-like macro: a namespace of that name turns into its expansion.
/// Capitals are the macros' (NULL, EOF, M_PI, INT_MAX); a few lower-case ones come from the C library and GCC's
/// GNU modes.
bool is_macro_name(const std::string& s) {
  const auto upper = [](char c) { return std::isupper(static_cast<unsigned char>(c)) != 0; };
  const auto lower = [](char c) { return std::islower(static_cast<unsigned char>(c)) != 0; };
  const bool capitals = std::any_of(s.begin(), s.end(), upper) && std::none_of(s.begin(), s.end(), lower);
  return capitals || one_of(s, "errno linux unix i386 math_errhandling complex imaginary noreturn");
}

/// Whether `s` is a name the C library (or POSIX) declares in the global namespace of a program that includes its
/// usual headers (<cmath>, <cstdio>, <cstdlib>, <cstdint>, <cstring>, <ctime>, <cctype>, <csignal>, <unistd.h>):
/// a top-level namespace of that name does not compile there.
bool is_global_c_name(const std::string& s) {
  static constexpr std::string_view kMath =
      "acos asin atan atan2 ceil cos cosh exp fabs floor fmod frexp ldexp log log10 modf pow sin sinh sqrt tan tanh "
      "acosh asinh atanh cbrt copysign erf erfc exp2 expm1 fdim fma fmax fmin hypot ilogb lgamma llrint llround log1p "
      "log2 logb lrint lround nan nearbyint nextafter nexttoward remainder remquo rint round scalbln scalbn tgamma "
      "trunc j0 j1 jn y0 y1 yn gamma drem finite significand exp10 pow10 sincos";
  static constexpr std::string_view kOther =
      "fpclassify isfinite isinf isnan isnormal signbit isgreater isgreaterequal isless islessequal islessgreater "
      "isunordered float_t double_t "
      "FILE fpos_t printf fprintf sprintf snprintf scanf fscanf sscanf vprintf vfprintf vsprintf vsnprintf puts fputs "
      "gets fgets putc getc fputc fgetc putchar getchar fopen fclose fflush freopen fread fwrite fseek ftell rewind "
      "fgetpos fsetpos clearerr feof ferror perror remove rename tmpfile tmpnam setbuf setvbuf ungetc stdin stdout "
      "stderr fileno popen pclose getline dprintf "
      "abs labs llabs div ldiv lldiv div_t ldiv_t lldiv_t atoi atol atoll atof strtol strtoll strtoul strtoull strtod "
      "strtof strtold rand srand random srandom malloc calloc realloc free abort exit atexit quick_exit at_quick_exit "
      "getenv setenv unsetenv system bsearch qsort mblen mbtowc wctomb mbstowcs wcstombs aligned_alloc posix_memalign "
      "size_t ptrdiff_t max_align_t wchar_t intptr_t uintptr_t intmax_t uintmax_t ssize_t off_t pid_t uid_t gid_t "
      "mode_t "
      "strcpy strncpy strcat strncat strcmp strncmp strchr strrchr strstr strlen strerror strtok memcpy memmove memset "
      "memcmp memchr strcoll strxfrm strspn strcspn strpbrk strdup strndup index rindex bzero bcopy "
      "time clock difftime mktime asctime ctime gmtime localtime strftime time_t clock_t tm timespec timeval "
      "isalnum isalpha isblank iscntrl isdigit isgraph islower isprint ispunct isspace isupper isxdigit tolower "
      "toupper signal raise sig_atomic_t sigaction jmp_buf longjmp "
      "read write open close pipe fork sleep usleep getpid getppid dup dup2 lseek unlink access chdir execv execve "
      "execvp select poll socket bind listen accept connect send recv environ optarg optind getopt sync alarm pause "
      "kill link symlink truncate main";
  if (one_of(s, kOther) || one_of(s, kMath)) return true;
  if (s.size() > 1 && (s.back() == 'f' || s.back() == 'l') && one_of(s.substr(0, s.size() - 1), kMath)) return true;
  // int8_t ... uint64_t, with their least and fast forms.
  for (const char* sign : {"int", "uint"})
    for (const char* form : {"", "_least", "_fast"})
      for (const char* bits : {"8", "16", "32", "64"})
        if (s == fmt::format("{}{}{}_t", sign, form, bits)) return true;
  return false;
}

}  // namespace

void check_namespace_name(const std::string& name) {
  const auto bad = [&](const std::string& why) {
    throw Error(fmt::format("--namespace '{}' {} (use identifiers such as robot::pendulum_policy)", printable(name), why));
  };
  std::size_t start = 0;
  for (;;) {
    const std::size_t end = std::min(name.find("::", start), name.size());
    const std::string part = name.substr(start, end - start);
    if (part.empty()) bad("has an empty part");
    if (std::isdigit(static_cast<unsigned char>(part[0]))) bad("has a part starting with a digit");
    for (char c : part)
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_') bad("is not a C++ identifier");
    if (is_keyword(part)) bad(fmt::format("uses the reserved name '{}'", part));
    if (is_macro_name(part))
      bad(fmt::format("uses '{}', which is spelt like a macro (NULL, EOF, M_PI, linux)", part));
    if (start == 0 && is_global_c_name(part))
      bad(fmt::format("starts with '{}', a global name of the C library (nest it: robot::{})", part, part));
    if (part.find("__") != std::string::npos || (part[0] == '_' && part.size() > 1 && std::isupper(static_cast<unsigned char>(part[1]))))
      bad("uses a name C++ reserves for the implementation");
    if (end == name.size()) return;
    start = end + 2;
  }
}

std::string policy_header_text(const ExportedPolicy& policy, const HeaderOptions& options) {
  return HeaderWriter(policy, options).text(options.namespace_name);
}

}  // namespace koop::cli
