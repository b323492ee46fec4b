#!/usr/bin/env bash
# The golden suite: runs a fixed set of forcesweep jobs, one or more per subcommand and arm family, at modest
# sizes, and writes a manifest of the SHA-256 of every output file. Two builds whose manifests are equal wrote the
# same bytes. Files that carry provenance or timings are left out of the manifest (run.json), and simulate's
# summary.json is hashed without the three keys of that kind that builds before 2026-12-25 wrote there (command,
# elapsed_s, steps_per_s; now in run.json), so that old and new builds compare.
#
#   scripts/golden.sh BIN OUTDIR        # e.g. scripts/golden.sh target/release/forcesweep /tmp/golden-new
#   diff /tmp/golden-old/MANIFEST /tmp/golden-new/MANIFEST
#
# Both the GPU path (lavapipe where there is no GPU) and the f64 path (--cpu) are covered.
set -euo pipefail
bin=$(realpath "$1")
out=$2
repo=$(cd "$(dirname "$0")/.." && pwd)
rm -rf "$out"
mkdir -p "$out/runs"
cd "$out/runs"
ln -s "$repo/examples" examples
ln -s "$repo/robots" robots
q0p=0,-0.785398,0,-2.356194,0,1.570796,0.785398
run() { # NAME ARGS…: stdout to NAME.out (kept in the manifest: eval and info print their results)
  local name=$1
  shift
  "$bin" "$@" >"$name.out" 2>"$name.err" || { echo "golden: $name failed:" >&2; cat "$name.err" >&2; exit 1; }
}
run eval-paper eval --arm paper --q 2.2,-1.2,1.77,-2.58 --at 2:1.0 --force 50,-86.6 --json
run eval-paper-free eval --arm paper --target 0,2.2 --q-free 2.2,-1.2 --branch minus --at 2:1.0
run eval-panda eval --arm panda --q $q0p --at panda_link4:0,0,0 --json
run eval-panda-pose eval --arm panda --q $q0p --at panda_link3:0.03,0.06,-0.1 --task pose --json
run info-panda info --arm panda
run sweep-paper sweep --arm paper --target 0,2.2 --at 2:1.0 --grid 256 --png --out sweep-paper
run sweep-paper-cpu sweep --arm paper --target 0,2.2 --at 2:1.0 --grid 128 --cpu --out sweep-paper-cpu
run sweep-six sweep --arm paper:6 --target 1,3 --at 3:0.5 --grid 16 --fields none --out sweep-six
run sweep-body sweep --arm paper --target 0,2.2 --body 4 --grid 64 --out sweep-body
run sweep-panda sweep --arm panda --target 0.4,0.1,0.5 --at panda_link4:0,0,0 --grid 8 --png --out sweep-panda
run sweep-panda-cpu sweep --arm panda --target 0.4,0.1,0.5 --at panda_link4:0,0,0 --grid 6 --cpu --out sweep-panda-cpu
run sweep-panda-pose sweep --arm panda --target-pose 0.307,0,0.59,1,0,0,0 --at panda_link4:0,0,0 --grid 64 --out sweep-panda-pose
run capability capability --arm panda --at panda_link4:0,0,0 --voxel 0.1 --samples 20000 --out capability
run capability-cpu capability --arm panda --at panda_link4:0,0,0 --voxel 0.1 --samples 5000 --cpu --out capability-cpu
run sim-hold simulate --scenario paper-hold --out sim-hold
run sim-line simulate --scenario paper-line --every 10 --out sim-line
run sim-panda simulate --scenario panda-hold --every 10 --out sim-panda
run mc montecarlo --rollouts 64 --out mc
run mc-cpu montecarlo --rollouts 16 --cpu --out mc-cpu
run mc-panda montecarlo --arm panda --rollouts 32 --out mc-panda
run mc-panda-cpu montecarlo --arm panda --rollouts 8 --cpu --out mc-panda-cpu
run render render sweep-paper --cmap magma --log --out render
cd "$out"
for f in runs/sim-*/summary.json runs/sim-*/*/summary.json; do
  [ -f "$f" ] || continue
  python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); [d.pop(k,None) for k in ("command","elapsed_s","steps_per_s")]; open(sys.argv[1]+".stable","w").write(json.dumps(d,sort_keys=True))' "$f"
done
find runs -type f ! -name run.json ! -name '*.err' ! -path 'runs/sim-*/summary.json' ! -path 'runs/sim-*/*/summary.json' -print0 |
  sort -z | xargs -0 sha256sum >MANIFEST
echo "golden: $(wc -l <MANIFEST) files in $out/MANIFEST"
