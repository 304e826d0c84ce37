# Sourced by the dev cost scripts (needs $BIN, the flockd binary).
# Until every Crazyflie's row says it may fly (telemetry in, supervisor past its checks), at
# most 20 s: before that preflight refuses the take-off.
# wait_ready SOCKET
wait_ready() {
  local i s n t
  for i in $(seq 200); do
    s=$("$BIN" ctl --socket "$1" status 2>/dev/null || true)
    n=$(grep -cE '^cf[0-9]+ +idle +armed ' <<<"$s" || true)
    t=$(grep -cE '^cf[0-9]+ ' <<<"$s" || true)
    if [ "$t" -gt 0 ] && [ "$n" = "$t" ]; then return 0; fi
    sleep 0.1
  done
  echo "not every Crazyflie ready to fly after 20 s; taking off anyway" >&2
}
