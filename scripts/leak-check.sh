#!/usr/bin/env bash
# Runs 1000 instantiate / initialise / step / save-restore / free cycles of the water and
# Dahlquist FMUs, 100 of the arm FMU (each builds a rapier world: 1000 would take 5 minutes
# under valgrind) and 2 of the planner FMU (each plans a throw at initialisation, about 30 s
# under valgrind), under valgrind's memcheck and fails on any definite or indirect leak or
# memory error; then 500 cycles each of the FMI 3.0 water and Dahlquist FMUs (target/fmu3,
# target/test-fmu3: the FMI 3.0 glue and the importer's FMI 3.0 side).
# Needs the FMUs (scripts/build-fmus.sh) and valgrind.
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-target}"
cycles="${1:-1000}"
if ! command -v valgrind >/dev/null; then
    echo "leak-check: valgrind is not installed (Debian package valgrind)" >&2
    exit 1
fi
# the workspace as the other builds select it (scripts/build-fmus.sh): nothing compiled twice
cargo build --release --quiet --workspace --all-features --example cycle
for entry in "$target/fmu/water.fmu:$cycles" "$target/test-fmu/dahlquist.fmu:$cycles" \
    "$target/fmu/arm.fmu:$(( (cycles + 9) / 10 ))" \
    "$target/fmu/planner.fmu:$(( (cycles + 499) / 500 ))" \
    "$target/fmu3/water.fmu:$(( (cycles + 1) / 2 ))" \
    "$target/test-fmu3/dahlquist.fmu:$(( (cycles + 1) / 2 ))"; do
    fmu="${entry%:*}"
    n="${entry##*:}"
    log="$target/leak-check-$(basename "$(dirname "$fmu")")-$(basename "$fmu" .fmu).log"
    if ! valgrind --quiet --leak-check=full --errors-for-leak-kinds=definite,indirect \
        --show-leak-kinds=definite,indirect --error-exitcode=99 \
        "$target/release/examples/cycle" "$fmu" "$n" >"$log" 2>&1; then
        cat "$log" >&2
        echo "leak-check: valgrind found leaks or errors in $fmu (log: $log)" >&2
        exit 1
    fi
    echo "leak-check: $(tail -n 1 "$log"): no leaks, no memory errors"
done
