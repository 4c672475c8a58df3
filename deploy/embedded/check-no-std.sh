#!/usr/bin/env bash
# Proves the fsw core and everything it depends on build and run without std or alloc.
#
#  0. The core crate is `#![no_std]` in every build: a host check of it with
#     `--cfg fluxpin_std_probe`, which adds one function that names `std::`, must fail
#     for want of `std` (and the same check without the cfg must succeed). A check, not
#     a build: the name is refused at resolution, before any code is generated.
#  1. Feature graph: `cargo tree -e normal,features` of fluxpin-fsw-core (and of the
#     no_std example workspace) enables no `std` or `alloc` feature on any crate, and
#     reaches no iceoryx2/std-only crate.
#  2. Link proof: the two `#![no_std] #![no_main]` binaries in fsw/nostd-check
#     (their own #[panic_handler], no #[global_allocator]) build. A dependency that
#     linked std would clash with the panic handler (duplicate lang item); one that
#     linked alloc would fail for want of a global allocator.
#  3. Symbols: `nm -C` on both binaries shows no std:: or alloc:: symbol and no
#     allocator entry point (__rust_alloc, __rdl_alloc, __rg_alloc).
#  4. Run: the port example flies its cycles and ends in Regulate; `size` is printed.
#
# Usage: deploy/embedded/check-no-std.sh [cycles]   (from anywhere; CI calls it from .ci/run)
# Honours CARGO_TARGET_DIR for the example's build: $CARGO_TARGET_DIR/nostd-check.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
cycles="${1:-600}"
fail() { echo "check-no-std: FAIL: $*" >&2; exit 1; }
for t in cargo nm size; do command -v "$t" >/dev/null || fail "$t not found (nm and size come with binutils)"; done

if [[ -n "${CARGO_TARGET_DIR:-}" ]]; then
  target="$CARGO_TARGET_DIR/nostd-check"
else
  target="$root/fsw/nostd-check/target"
fi

echo "-- 0. a host check of the core that names std:: does not compile"
probe_target="${CARGO_TARGET_DIR:-$root/target}/std-probe"
(cd "$root" && cargo rustc -q -p fluxpin-fsw-core --lib --profile check --target-dir "$probe_target") \
  || fail "the core does not build on the host without the probe"
if probe_out="$(cd "$root" && cargo rustc -q -p fluxpin-fsw-core --lib --profile check --target-dir "$probe_target" -- --cfg fluxpin_std_probe 2>&1)"; then
  fail "the core built with a function that names std:: (is it still #![no_std]?)"
fi
grep -qE "(use of unresolved module or unlinked crate|failed to resolve: use of undeclared crate or module) \`std\`" <<<"$probe_out" \
  || fail "the std probe failed, but not for want of std:"$'\n'"$probe_out"
echo "   std:: in the core: refused by the compiler, as it must be"

echo "-- 1. feature graph of fluxpin-fsw-core"
tree="$(cd "$root" && cargo tree -p fluxpin-fsw-core -e normal,features --prefix none)"
bad="$(grep -E 'feature "(std|alloc)"' <<<"$tree" | sort -u || true)"
[[ -z "$bad" ]] || fail "a dependency of the core enables std/alloc:"$'\n'"$bad"
for c in iceoryx2 tracing serde_json toml plotters libc; do
  if grep -qE "^$c v" <<<"$tree"; then fail "the no_std core depends on $c"; fi
done
echo "   crates: $(grep -E '^[a-z0-9_-]+ v' <<<"$tree" | awk '{print $1}' | sort -u | tr '\n' ' ')"
echo "   no std/alloc feature enabled"

tree2="$(cd "$root/fsw/nostd-check" && cargo tree -e normal,features --prefix none)"
bad="$(grep -E 'feature "(std|alloc)"' <<<"$tree2" | sort -u || true)"
[[ -z "$bad" ]] || fail "the no_std example enables std/alloc:"$'\n'"$bad"
echo "   example workspace: no std/alloc feature enabled"

echo "-- 2. link: #![no_std] #![no_main] binaries, panic = abort, no global allocator"
(cd "$root/fsw/nostd-check" && cargo build --release --target-dir "$target")
bins=("$target/release/fluxpin-nostd-check" "$target/release/fluxpin-port-example")

echo "-- 3. symbols"
for b in "${bins[@]}"; do
  syms="$(nm -C "$b")"
  hits="$(grep -E ' (std|alloc)::|__rust_alloc|__rdl_alloc|__rg_alloc|__rust_alloc_error_handler' <<<"$syms" | head -5 || true)"
  [[ -z "$hits" ]] || fail "$(basename "$b") has std/alloc symbols:"$'\n'"$hits"
  echo "   $(basename "$b"): $(wc -l <<<"$syms") symbols, none from std or alloc"
done

echo "-- 4. run"
"$target/release/fluxpin-nostd-check"
out="$("$target/release/fluxpin-port-example" "$cycles")"
grep -vE '^cmd ' <<<"$out" | grep -vE '^f32 k=' || true
grep -qE "^summary cycles=$cycles .* mode_f64=1 mode_f32=1 rejects=0" <<<"$out" \
  || fail "the port example did not regulate through $cycles cycles"
[[ "$(grep -cE '^cmd ' <<<"$out")" == "$cycles" ]] || fail "expected $cycles command lines"
size "${bins[@]}"
echo "check-no-std: ok"
