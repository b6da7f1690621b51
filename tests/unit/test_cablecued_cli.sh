#!/bin/bash
# cablecued's command line and installation (issue 6, items 7): --version, --check-config on
# the shipped and on a broken configuration, the refusal to run without SCHED_FIFO unless the
# configuration allows it, and `cmake --install` putting programs, configuration, unit and
# documentation in place.  usage: test_cablecued_cli.sh SOURCE_DIR BUILD_DIR
set -u
src=$1 build=$2
bin=$build/bin
tmp=$(mktemp -d /tmp/cablecue-cli-XXXXXX)
trap 'kill $sim 2>/dev/null; rm -rf "$tmp"' EXIT
fail=0
check() {  # DESCRIPTION COMMAND...
  local what=$1; shift
  if "$@"; then echo "  ok   $what"; else echo "  FAIL $what"; fail=1; fi
}

out=$("$bin/cablecued" --version); rc=$?
check "--version prints the version ($out)" test $rc -eq 0 -a "$out" = "cablecued 0.1.0"

out=$("$bin/cablecued" --config "$src/config/cablecue.yaml" --check-config 2>&1); rc=$?
check "--check-config accepts the shipped configuration: $out" test $rc -eq 0

cp "$src"/config/*.yaml "$tmp/"
sed -i 's/^  horizon: .*/  horizon: 1/' "$tmp/controller.yaml"
sed -i 's/^  command:/  commnd:/' "$tmp/daemon.yaml"
out=$("$bin/cablecued" --config "$tmp/cablecue.yaml" --check-config 2>&1); rc=$?
echo "$out" | sed 's/^/       /'
check "--check-config rejects a broken file with exit 1" test $rc -eq 1
check "... naming file, line, key, expected and got" \
  grep -q "controller.yaml:[0-9]*:[0-9]*: controller.horizon: expected an integer in \[2, 1000\], got 1" <<< "$out"
check "... and every error (the unknown key too, with a suggestion)" \
  grep -q "daemon.commnd: unknown key (did you mean command?)" <<< "$out"

# Without CAP_SYS_NICE and with RLIMIT_RTPRIO 0, SCHED_FIFO is refused: the daemon must say so
# and exit 1, unless daemon.realtime.allow_non_realtime.
cp "$src"/config/*.yaml "$tmp/"
link=@cablecue-cli-$$
cat > "$tmp/can.yaml" <<YAML
can:
  backend: unix_link
  unix_link_path: '$link'
YAML
sed -i "s|^    directory: /var/log/cablecue.*|    directory: $tmp/telemetry|; s|^    socket_path: .*|    socket_path: $tmp/cablecued.sock|" "$tmp/daemon.yaml"
"$bin/cablecue-sim" --config "$tmp/cablecue.yaml" --unix "$link" --ready-file "$tmp/ready" \
  > "$tmp/sim.out" 2>&1 &
sim=$!
for _ in $(seq 50); do [ -f "$tmp/ready" ] && break; sleep 0.1; done
unprivileged=(setpriv --bounding-set=-sys_nice --inh-caps=-sys_nice prlimit --rtprio=0 --)
out=$(timeout 20 "${unprivileged[@]}" "$bin/cablecued" --config "$tmp/cablecue.yaml" 2>&1); rc=$?
echo "$out" | tail -2 | sed 's/^/       /'
check "without real-time priority cablecued refuses to start (exit $rc)" test $rc -eq 1
check "... and says why" grep -q "SCHED_FIFO" <<< "$out"

# cmake --install: the usual places under a prefix.
prefix=$tmp/prefix
cmake --install "$build" --prefix "$prefix" > "$tmp/install.log" 2>&1
check "cmake --install succeeds" test $? -eq 0
for f in bin/cablecued bin/cablecuectl bin/cablecue-send bin/cablecue-sim etc/cablecue/cablecue.yaml \
         etc/cablecue/daemon.yaml lib/systemd/system/cablecued.service lib/sysusers.d/cablecue.conf \
         share/doc/cablecue/operating.md share/doc/cablecue/configuration.md \
         share/cablecue/tools/plot_telemetry.py share/cablecue/maneuvers/car_slalom.csv; do
  check "installed $f" test -e "$prefix/$f"
done
out=$("$prefix/bin/cablecued" --config "$prefix/etc/cablecue/cablecue.yaml" --check-config 2>&1)
check "the installed configuration validates: $out" test $? -eq 0
exit $fail
