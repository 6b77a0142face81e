#!/usr/bin/env bash
# `cmake --install` into a temporary prefix, then from outside the source tree: a consumer built with
# find_package(volscope) (tests/install/) renders the box phantom; the installed volscope finds its presets and its
# bench at run time, and links no peer (neither VolPack nor Google Benchmark).
# Usage: install_test.sh BUILD_DIR SOURCE_DIR [SANITIZE: ON or OFF]
set -u
build=$(readlink -f "$1")
source_dir=$(readlink -f "$2")
sanitize=${3:-OFF}
# shellcheck source=shell_harness.sh
. "$(dirname "$(readlink -f "$0")")/shell_harness.sh"

prefix=$work/prefix
if cmake --install "$build" --prefix "$prefix" >install.log 2>&1; then pass; else fail "cmake --install: $(tail -n 5 install.log)"; fi
for f in bin/volscope libexec/volscope/volscope-bench share/volscope/presets/ct-bone.json \
         include/volscope/render/renderers.h include/volscope/glad/gl.h lib/cmake/volscope/volscopeConfig.cmake; do
  [ -e "$prefix/$f" ] && pass || fail "the install lacks $f"
done

# The consumer, built against the prefix alone (a sanitized build's libraries want the sanitizers at link time).
flags=()
[ "$sanitize" = ON ] && flags=(-DCMAKE_CXX_FLAGS=-fsanitize=address,undefined -DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined)
cp -r "$source_dir/tests/install" consumer
if cmake -S consumer -B consumer/build -DCMAKE_PREFIX_PATH="$prefix" "${flags[@]}" >configure.log 2>&1 &&
   cmake --build consumer/build -j2 >build.log 2>&1; then pass
else fail "the consumer did not build: $(tail -n 8 configure.log build.log)"; fi
if [ -x consumer/build/render_box ] && consumer/build/render_box box.png >box.txt 2>&1; then
  # render_box checks its own image too (opaque in the centre, empty in the corner); here its figures are read back.
  read -r _ _ centre _ _ corner <box.txt
  python3 -c "import sys; sys.exit(0 if $centre > 0.99 and $corner == 0 else 1)" && pass || fail "render_box: $(cat box.txt)"
else fail "render_box did not run: $(cat box.txt 2>/dev/null)"; fi

# The installed program, run from here: presets from PREFIX/share, the bench from PREFIX/libexec.
volscope=$prefix/bin/volscope
"$volscope" presets >presets.txt 2>&1 && grep -q "^ct-bone" presets.txt && pass || fail "volscope presets: $(cat presets.txt)"
"$volscope" generate box box.nrrd --size 12 >/dev/null 2>&1 &&
  "$volscope" render box.nrrd --renderer reference --preset ct-bone --size 24x24 --output r.png >render.txt 2>&1 && [ -s r.png ] \
  && pass || fail "installed volscope render: $(cat render.txt)"
"$volscope" bench --help >bench.txt 2>&1 && grep -q -- "--quick" bench.txt && pass || fail "installed volscope bench: $(cat bench.txt)"
ldd "$volscope" >ldd.txt
grep -qiE "libvolpack|libbenchmark" ldd.txt && fail "volscope links a peer: $(grep -iE 'volpack|benchmark' ldd.txt)" || pass

finish
