#!/usr/bin/env bash
# koop plot and koop render as a user meets them: valid PNG, SVG, GIF and MP4 files from tiny runs made here,
# and bad input answered with one line on stderr, exit 2 and no file left behind.
# Usage: plot_render_test.sh PATH/TO/koop
set -u
koop=$(realpath "$1")
# shellcheck source=lib.sh
source "$(dirname "$0")/lib.sh"

# is_png FILE WIDTH HEIGHT / is_svg FILE / is_gif FILE / is_mp4 FILE: the file's header says what it is.
is_png() {
  python3 - "$@" <<'PY'
import struct, sys
data = open(sys.argv[1], "rb").read()
assert data[:8] == b"\x89PNG\r\n\x1a\n", "no PNG signature"
w, h = struct.unpack(">II", data[16:24])
assert (w, h) == (int(sys.argv[2]), int(sys.argv[3])), (w, h)
PY
}
is_svg() { python3 -c 'import sys, xml.dom.minidom as m; assert m.parse(sys.argv[1]).documentElement.tagName == "svg"' "$1"; }
is_gif() { [ "$(head -c 6 "$1")" = "GIF89a" ] && [ "$(stat -c %s "$1")" -gt 1000 ]; }
is_mp4() { [ "$(head -c 8 "$1" | tail -c 4)" = "ftyp" ] && [ "$(stat -c %s "$1")" -gt 1000 ]; }
no_temp_files() { ! ls "$tmp"/*.tmp-* >/dev/null 2>&1 || fail "$1: a temporary file was left: $(ls "$tmp"/*.tmp-*)"; }

# Three tiny Pendulum runs: two seeds of mlp (one curve with a band) and one koopman run.
train() {
  "$koop" train --env Pendulum --policy "$1" --seed "$2" --steps 4096 --set ppo.num_steps=128 \
    --set ppo.num_minibatches=4 --set train.eval_episodes=0 --out "$tmp/$3" --quiet >"$tmp/train.out" 2>&1 ||
    fail "training $3 failed: $(cat "$tmp/train.out")"
}
train mlp 1 mlp-s1
train mlp 2 mlp-s2
train koopman 1 koopman-s1

# ----- koop plot -----
"$koop" plot "$tmp/mlp-s1" "$tmp/mlp-s2" "$tmp/koopman-s1" -o "$tmp/curves.png" >"$tmp/plot.out" 2>&1 ||
  fail "plot of three runs failed: $(cat "$tmp/plot.out")"
is_png "$tmp/curves.png" 800 500 || fail "plot did not write an 800x500 PNG"
grep -q "3 runs in 2 curves" "$tmp/plot.out" || fail "two seeds of mlp were not grouped: $(cat "$tmp/plot.out")"
"$koop" plot "$tmp/mlp-s1" "$tmp/mlp-s2" "$tmp/koopman-s1" --each -o "$tmp/each.png" >"$tmp/plot.out" 2>&1 ||
  fail "plot --each failed: $(cat "$tmp/plot.out")"
grep -q "3 runs in 3 curves" "$tmp/plot.out" || fail "plot --each grouped the seeds: $(cat "$tmp/plot.out")"
"$koop" plot "$tmp/mlp-s1" "$tmp/koopman-s1" -o "$tmp/curves.svg" --x time --smooth 3 --size 640x400 \
  >"$tmp/plot.out" 2>&1 || fail "SVG plot failed: $(cat "$tmp/plot.out")"
is_svg "$tmp/curves.svg" || fail "plot did not write an SVG"
"$koop" plot "$tmp/mlp-s1" "$tmp/mlp-s2" --metric length_mean --band std -o "$tmp/length.png" >/dev/null 2>&1 ||
  fail "plot of length_mean with a std band failed"
(cd "$tmp" && "$koop" plot mlp-s1 >/dev/null 2>&1) || fail "plot with the default output failed"
is_png "$tmp/return_mean.png" 800 500 || fail "plot without -o did not write return_mean.png"
before=$(cksum <"$tmp/curves.png")

mkdir "$tmp/empty-dir"
expect_error 2 "a directory without metrics" -- plot "$tmp/empty-dir" -o "$tmp/x.png"
grep -q "metrics.csv" "$tmp/err" || fail "no metrics: the message does not name metrics.csv: $(cat "$tmp/err")"
expect_error 2 "a missing run directory" -- plot "$tmp/no-such-run" -o "$tmp/x.png"
expect_error 2 "an unknown metric" -- plot "$tmp/mlp-s1" --metric reward -o "$tmp/x.png"
grep -q "return_mean" "$tmp/err" || fail "unknown metric: the message does not list the metrics: $(cat "$tmp/err")"
expect_error 2 "an unknown x axis" -- plot "$tmp/mlp-s1" --x episodes -o "$tmp/x.png"
expect_error 2 "a zero smoothing window" -- plot "$tmp/mlp-s1" --smooth 0 -o "$tmp/x.png"
expect_error 2 "a bad size" -- plot "$tmp/mlp-s1" --size 800 -o "$tmp/x.png"
expect_error 2 "an unwritable output" -- plot "$tmp/mlp-s1" -o /nonexistent-dir/curves.png
grep -q "/nonexistent-dir/curves.png" "$tmp/err" || fail "unwritable output: the message does not name the path"
expect_error 2 "an output that is a directory" -- plot "$tmp/mlp-s1" -o "$tmp/empty-dir"
expect_error 2 "an unknown picture format" -- plot "$tmp/mlp-s1" -o "$tmp/curves.jpg"
grep -q ".svg" "$tmp/err" || fail "unknown format: the message does not name the formats"
expect_error 2 "no run directory" -- plot -o "$tmp/x.png"
cp -r "$tmp/mlp-s1" "$tmp/broken"
printf '1,2048,oops\n' >>"$tmp/broken/metrics.csv"
expect_error 2 "a malformed metrics.csv" -- plot "$tmp/broken" -o "$tmp/x.png"
grep -q "metrics.csv:" "$tmp/err" || fail "malformed metrics: the message does not name file and line"
expect_error 2 "a bad run among good ones" -- plot "$tmp/mlp-s1" "$tmp/empty-dir" -o "$tmp/curves.png"
[ "$(cksum <"$tmp/curves.png")" = "$before" ] || fail "a failed plot changed the existing curves.png"
[ -e "$tmp/x.png" ] && fail "a failed plot wrote x.png"
no_temp_files "plot"

# ----- koop render -----
ckpt="$tmp/mlp-s1/checkpoints/best.koop"
"$koop" render --checkpoint "$ckpt" --max-steps 50 -o "$tmp/frames/" >"$tmp/render.out" 2>&1 ||
  fail "render to PNG frames failed: $(cat "$tmp/render.out")"
[ "$(ls "$tmp/frames" | wc -l)" -eq 51 ] || fail "50 steps should give 51 frames, got $(ls "$tmp/frames" | wc -l)"
is_png "$tmp/frames/frame_00050.png" 600 400 || fail "the last frame is not a 600x400 PNG"
"$koop" render --checkpoint "$ckpt" --max-steps 50 --every 5 --size 320x240 -o "$tmp/small/" >/dev/null 2>&1 ||
  fail "render with --every 5 failed"
[ "$(ls "$tmp/small" | wc -l)" -eq 11 ] || fail "--every 5 over 50 steps should give 11 frames"
is_png "$tmp/small/frame_00000.png" 320 240 || fail "--size 320x240 was not kept"
"$koop" render --checkpoint "$ckpt" --max-steps 50 --episodes 2 -o "$tmp/rollout.gif" >"$tmp/render.out" 2>&1 ||
  fail "render to GIF failed: $(cat "$tmp/render.out")"
is_gif "$tmp/rollout.gif" || fail "render did not write a GIF"
grep -q "episode returns" "$tmp/render.out" || fail "render does not report the episode returns"
"$koop" render --checkpoint "$ckpt" --max-steps 50 -o "$tmp/rollout.mp4" >/dev/null 2>&1 || fail "render to MP4 failed"
is_mp4 "$tmp/rollout.mp4" || fail "render did not write an MP4"
# The episodes render draws are those eval scores with the same seed.
"$koop" eval --checkpoint "$ckpt" --episodes 2 --seed 7 --deterministic --json "$tmp/eval.json" >/dev/null 2>&1
"$koop" render --checkpoint "$ckpt" --episodes 2 --seed 7 --every 50 -o "$tmp/eval-frames/" >"$tmp/render.out" 2>&1
python3 - "$tmp/eval.json" "$tmp/render.out" <<'PY' || fail "render's episode returns differ from eval's"
import json, re, sys
mean = json.load(open(sys.argv[1]))[0]["mean_return"]
returns = [float(r) for r in re.search(r"episode returns (.*)", open(sys.argv[2]).read()).group(1).split(", ")]
assert abs(sum(returns) / len(returns) - mean) < 0.1, (returns, mean)
PY
"$koop" render --env BipedalWalker --actions random --max-steps 20 -o "$tmp/walker/" >/dev/null 2>&1 ||
  fail "render of the walker with random actions failed"
[ "$(ls "$tmp/walker" | wc -l)" -eq 21 ] || fail "20 walker steps should give 21 frames"
"$koop" render --env InvertedPendulumSwingup --actions zero --max-steps 10 -o "$tmp/cartpole/" >/dev/null 2>&1 ||
  fail "render of InvertedPendulumSwingup with zero actions failed"

expect_error 2 "render without checkpoint or env" -- render -o "$tmp/x.gif"
grep -q "Pendulum" "$tmp/err" || fail "no env: the message does not list the envs"
expect_error 2 "render of an unknown env" -- render --env NoSuchEnv -o "$tmp/x.gif"
grep -q "BipedalWalker" "$tmp/err" || fail "unknown env: the message does not list the envs"
expect_error 2 "render of a missing checkpoint" -- render --checkpoint "$tmp/none.koop" -o "$tmp/x.gif"
expect_error 2 "render to an unknown format" -- render --env Pendulum -o "$tmp/x.avi"
expect_error 2 "render to an unwritable path" -- render --env Pendulum --max-steps 5 -o /nonexistent-dir/x.gif
expect_error 2 "render into a non-empty directory" -- render --env Pendulum --max-steps 5 -o "$tmp/frames/"
expect_error 2 "render of a policy on an env of another shape" -- render --checkpoint "$ckpt" --env BipedalWalker \
  -o "$tmp/x.gif"
expect_error 2 "--actions with a checkpoint" -- render --checkpoint "$ckpt" --actions zero -o "$tmp/x.gif"
expect_error 2 "--sample without a checkpoint" -- render --env Pendulum --sample -o "$tmp/x.gif"
PATH=/nonexistent "$koop" render --env Pendulum --max-steps 5 -o "$tmp/x.gif" >"$tmp/out" 2>"$tmp/err"
[ $? -eq 2 ] && [ "$(wc -l <"$tmp/err")" -eq 1 ] && grep -q "install the Debian package ffmpeg" "$tmp/err" ||
  fail "render without ffmpeg: $(cat "$tmp/err")"
[ -e "$tmp/x.gif" ] && fail "a failed render wrote x.gif"
# A stop signal in the middle of a render: exit 128 + the signal, no video, no temporary file.
for sig in TERM HUP; do
  "$koop" render --env Pendulum --episodes 500 -o "$tmp/stopped.gif" >"$tmp/stop.out" 2>&1 &
  pid=$!
  for _ in $(seq 300); do grep -q "koop render:" "$tmp/stop.out" && break; sleep 0.1; done
  sleep 0.5
  kill -s "$sig" "$pid"
  wait "$pid"
  got=$?
  [ "$got" -eq $((128 + $(kill -l "$sig"))) ] || fail "render stopped by SIG$sig: exit $got: $(cat "$tmp/stop.out")"
  [ -e "$tmp/stopped.gif" ] && fail "a render stopped by SIG$sig wrote its video"
  sleep 0.5  # ffmpeg, reading the closed pipe, ends after koop
  no_temp_files "render stopped by SIG$sig"
  [ "$(find "$tmp" -maxdepth 1 -name 'stopped.gif.tmp*')" = "" ] || fail "render stopped by SIG$sig left a temporary file"
done
no_temp_files "render"

finish "plot/render"
