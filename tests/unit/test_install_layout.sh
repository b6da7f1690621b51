#!/bin/bash
# What a user gets from `cmake --install` (and so from the Debian package, which CPack makes
# from the same rules): --version of both programs, --check-config on the installed
# configuration, a systemd unit generated from the install directories (ExecStartPre check,
# a reload that reports rejection, bound to the CAN device, sandboxed), the tmpfiles.d age
# limit on telemetry, the service user, every document and the man pages.
# usage: test_install_layout.sh SOURCE_DIR BUILD_DIR
set -u
src=$1 build=$2
tmp=$(mktemp -d /tmp/cablecue-layout-XXXXXX)
trap 'rm -rf "$tmp"' EXIT
fail=0
check() {  # DESCRIPTION COMMAND...
  local what=$1; shift
  if "$@"; then echo "  ok   $what"; else echo "  FAIL $what"; fail=1; fi
}
version=$(sed -n 's/^project(cablecue VERSION \([0-9.]*\).*/\1/p' "$src/CMakeLists.txt")

out=$("$build/bin/cablecuectl" --version 2>&1); rc=$?
check "cablecuectl --version prints the version ($out)" test $rc -eq 0 -a "$out" = "cablecuectl $version"
out=$("$build/bin/cablecued" --version 2>&1); rc=$?
check "cablecued --version prints the version ($out)" test $rc -eq 0 -a "$out" = "cablecued $version"

# Install with the configured prefix into a scratch root, as dpkg would.
root=$tmp/root
DESTDIR=$root cmake --install "$build" > "$tmp/install.log" 2>&1
check "cmake --install into a scratch root succeeds" test $? -eq 0
prefix=$(sed -n 's/^CMAKE_INSTALL_PREFIX:PATH=//p' "$build/CMakeCache.txt")
unit=$root$prefix/lib/systemd/system/cablecued.service
check "the unit is installed under the prefix" test -f "$unit"
exec_start=$(sed -n 's/^ExecStart=//p' "$unit")
binary=${exec_start%% *}
conf=$(sed -n 's/.*--config \([^ ]*\).*/\1/p' <<< "$exec_start")
check "ExecStart runs the installed program ($binary)" test -x "$root$binary"
check "... with the installed configuration ($conf)" test -f "$root$conf"
check "ExecStartPre checks that configuration first" \
  grep -qx "ExecStartPre=$binary --check-config --config $conf" "$unit"
check "ExecReload asks cablecuectl (exits 1 on a rejected file), not a bare SIGHUP" \
  grep -qx "ExecReload=+${binary%/*}/cablecuectl reload" "$unit"
check "... and that cablecuectl is installed there" test -x "$root${binary%/*}/cablecuectl"
iface=$(sed -n 's/^  interface: *\([^ #]*\).*/\1/p' "$src/config/can.yaml")
check "the unit binds to the shipped CAN interface ($iface)" \
  grep -qx "BindsTo=sys-subsystem-net-devices-$iface.device" "$unit"
check "... and starts after it" grep -q "^After=.*sys-subsystem-net-devices-$iface.device" "$unit"
check "system calls filtered" grep -qx "SystemCallFilter=@system-service" "$unit"
check "other processes invisible" grep -qx "ProtectProc=invisible" "$unit"
check "only CAP_SYS_NICE and CAP_IPC_LOCK" \
  grep -qx "CapabilityBoundingSet=CAP_SYS_NICE CAP_IPC_LOCK" "$unit"
check "no @...@ left from the template" bash -c "! grep -q '@[A-Z_]*@' '$unit'"

out=$("$root$binary" --check-config --config "$root$conf" 2>&1); rc=$?
check "the installed cablecued accepts the installed configuration: $out" test $rc -eq 0
cp "$root${conf%/*}"/*.yaml "$tmp/"
sed -i 's/^  interface: .*/  interface: a-name-far-too-long-for-linux/' "$tmp/can.yaml"
out=$("$root$binary" --check-config --config "$tmp/cablecue.yaml" 2>&1); rc=$?
check "... and rejects a broken copy with exit 1" test $rc -eq 1
check "... naming file:line and the key ($out)" grep -q "can.yaml:[0-9]*:[0-9]*: can.interface: " <<< "$out"

# Another prefix at install time: the unit follows it (it is generated when installing).
other=$tmp/other
cmake --install "$build" --prefix "$other" > "$tmp/install-other.log" 2>&1
check "cmake --install --prefix succeeds" test $? -eq 0
check "... and its unit runs that prefix's program with that prefix's configuration" \
  grep -qx "ExecStart=$other/bin/cablecued --config $other/etc/cablecue/cablecue.yaml" \
  "$other/lib/systemd/system/cablecued.service"
check "... which is there" test -f "$other/etc/cablecue/cablecue.yaml"

tmpfiles=$root$prefix/lib/tmpfiles.d/cablecue.conf
check "tmpfiles.d bounds the telemetry directory by age" \
  grep -Eq '^[de] /var/log/cablecue .* [0-9]+[dhw]$' "$tmpfiles"
telemetry_dir=$(sed -n 's/^    directory: *\([^ #]*\).*/\1/p' "$src/config/daemon.yaml")
check "... the directory the shipped configuration writes to ($telemetry_dir)" \
  test "$telemetry_dir" = /var/log/cablecue
check "the service user (sysusers.d)" grep -q '^u cablecue ' "$root$prefix/lib/sysusers.d/cablecue.conf"
check "the unit runs as that user" grep -qx "User=cablecue" "$unit"

doc=$root$prefix/share/doc/cablecue
for d in "$src"/docs/*.md; do
  check "installed doc $(basename "$d")" test -f "$doc/$(basename "$d")"
done
for page in man8/cablecued.8 man1/cablecuectl.1; do
  f=$root$prefix/share/man/$page.gz
  check "man page $page" bash -c "gzip -dc '$f' | grep -q '^\.TH '"
done
# The man pages list every option the programs' --help does.
for prog in cablecued:man8/cablecued.8 cablecuectl:man1/cablecuectl.1; do
  name=${prog%%:*} page=$root$prefix/share/man/${prog#*:}.gz
  for opt in $("$build/bin/$name" --help | grep -o -- '--[a-z][a-z-]*' | sort -u); do
    check "$name man page documents $opt" \
      bash -c "gzip -dc '$page' | sed 's/\\\\-/-/g' | grep -q -- '$opt'"
  done
done
exit $fail
