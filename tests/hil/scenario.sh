#!/bin/bash
# scenario.sh NAME SIM MASTER OUTDIR — one HIL scenario on $CAN_IFACE (run it through
# run-on-vcan): candump records the bus, cablecue-sim emulates the drives, hil_master drives them.
set -u
name=$1 sim=$2 master=$3 out=$4
iface=${CAN_IFACE:-vcan0}
cd "$out" || exit 2
rm -f candump.log sim.stats sim.csv sim.ready master.log master.summary enabled
ctl=@cablecue-sim-$name-$$

wait_for_file() {  # FILE TENTHS
  for _ in $(seq "$2"); do
    [ -f "$1" ] && return 0
    sleep 0.1
  done
  return 1
}

candump -D -r 8388608 -L "$iface" > candump.log &
dump=$!
# UML stalls for hundreds of ms under load: wider watchdogs than the production defaults.
hb_ms=${CABLECUE_HIL_HEARTBEAT_MS:-1000}
rpdo_ms=${CABLECUE_HIL_RPDO_TIMEOUT_MS:-800}
sim_args=(--iface "$iface" --control "$ctl" --record sim.csv --stats sim.stats --ready-file sim.ready
          --rpdo-timeout-ms "$rpdo_ms")
[ "$name" = loss ] && sim_args+=(--loss 0.05 --seed 5)
"$sim" "${sim_args[@]}" > sim.out 2>&1 &
simpid=$!
if ! wait_for_file sim.ready 100; then
  echo "scenario: cablecue-sim did not start"; cat sim.out; exit 2
fi

master_args=(--iface "$iface" --log master.log --summary master.summary --sim "$sim"
             --sim-control "$ctl" --window-ms "${CABLECUE_HIL_WINDOW_MS:-40}" --cycles 200
             --heartbeat-timeout-ms "$hb_ms")
status=0
case $name in
  run|loss|heartbeat-loss|emcy|bus-off)
    "$master" "${master_args[@]}" --scenario "$name" > master.out 2>&1
    status=$?
    ;;
  kill)
    "$master" "${master_args[@]}" --scenario endless --enabled-file enabled > master.out 2>&1 &
    mpid=$!
    if wait_for_file enabled 200; then
      sleep 1
      kill -9 "$mpid"
    else
      status=1
    fi
    wait "$mpid" 2>/dev/null
    sleep 2  # the drives' watchdogs act now
    ;;
  *) echo "scenario: unknown $name"; status=2 ;;
esac
sleep 0.3
kill -TERM "$simpid"
wait "$simpid"
sim_status=$?
kill -INT "$dump"
wait "$dump" 2>/dev/null
echo "--- master ($name) ---"; cat master.out
echo "--- sim ---"; cat sim.out
[ $sim_status -ne 0 ] && { echo "scenario: cablecue-sim exited with $sim_status"; status=1; }
exit $status
