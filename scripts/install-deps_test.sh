#!/bin/sh
# Test of scripts/install-deps.sh against stand-ins for dpkg-query, id and apt-get (nothing is installed): it
# installs with --no-install-recommends, refuses and installs nothing when apt's simulation would remove a package
# (naming libvtk9-dev when that is one), and does nothing when every package is there. Exits non-zero on a mismatch.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
mkdir "$dir/bin"
# dpkg-query: a package is installed if its name is a line of $dir/installed, every package once $dir/all-installed exists
cat >"$dir/bin/dpkg-query" <<STUB
#!/bin/sh
for a; do p=\$a; done
[ -e "$dir/all-installed" ] && printf 'install ok installed' && exit 0
grep -qx "\$p" "$dir/installed" 2>/dev/null && printf 'install ok installed' && exit 0
exit 1
STUB
printf '#!/bin/sh\necho 0\n' >"$dir/bin/id"
# apt-get: -s prints $dir/simulation; install appends its arguments to $dir/apt.log
cat >"$dir/bin/apt-get" <<STUB
#!/bin/sh
case " \$* " in
  *" -s "*) cat "$dir/simulation" ;;
  *" update "*) ;;
  *" install "*) echo "\$*" >>"$dir/apt.log" ;;
esac
STUB
chmod +x "$dir/bin/"*
run() { PATH="$dir/bin:$PATH" bash "$here/install-deps.sh" "$@" >"$dir/out" 2>&1; }
fail() { echo "install-deps_test: $*" >&2; cat "$dir/out" >&2; exit 1; }

# 1. A clean simulation: the missing packages go in without their recommends.
printf 'Inst liggghts (3.8.0)\nInst hyperfine (1.15.0)\n' >"$dir/simulation"
printf 'cmake\n' >"$dir/installed"
run --bench || fail "a clean install failed"
grep -q -- "--no-install-recommends" "$dir/apt.log" || fail "apt-get install without --no-install-recommends"
grep -q "liggghts" "$dir/apt.log" && ! grep -qw "cmake" "$dir/apt.log" || fail "not the missing packages only"

# 2. apt would remove python3-vtk9 and libvtk9-dev (the ParaView conflict): refuse, name them, install nothing.
rm -f "$dir/apt.log"
printf 'Remv libvtk9-dev [9.1.0]\nRemv python3-vtk9 [9.1.0]\nInst python3-paraview (5.11.0)\n' >"$dir/simulation"
if run --bench; then fail "went ahead although apt would remove libvtk9-dev"; fi
[ ! -e "$dir/apt.log" ] || fail "apt-get install ran although the script refused"
grep -q "refusing.*would make apt remove: libvtk9-dev python3-vtk9" "$dir/out" || fail "no refusal naming the removals"
grep -q "lpbf needs libvtk9-dev" "$dir/out" || fail "does not say the project needs libvtk9-dev"

# 3. Everything installed: nothing to do.
touch "$dir/all-installed"
run || fail "an up-to-date system failed"
grep -q "already installed" "$dir/out" && [ ! -e "$dir/apt.log" ] || fail "did something on an up-to-date system"
echo "install-deps_test: ok"
