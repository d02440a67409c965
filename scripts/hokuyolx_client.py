"""Reads the emulated URG-04LX (`rover sim-device --tcp PORT`) with hokuyolx,
a SCIP 2.0 client nobody on this team wrote, and prints what it got as one
JSON object. Used by tests/hardware.rs.

usage: PYTHONPATH=.pydeps python3 scripts/hokuyolx_client.py PORT
"""
import json
import sys

from hokuyolx import HokuyoLX

port = int(sys.argv[1])
# time_sync: TM0, then TM1 ten times, then TM2; update_info: PP.
laser = HokuyoLX(addr=("127.0.0.1", port), convert_time=False)
out = {
    "version": laser.version(),
    "parameters": laser.sensor_parameters(),
    "state": laser.sensor_state(),
    "tzero_ms": laser.tzero,
}
ts, dist = laser.get_dist()
out["gd"] = {"timestamp_ms": int(ts), "ranges_mm": [int(d) for d in dist]}
out["md"] = [
    {"timestamp_ms": int(ts), "ranges_mm": [int(d) for d in scan], "pending": pending}
    for scan, ts, pending in laser.iter_dist(scans=3)
]
laser.close()
print(json.dumps(out, default=str))
