"""Another process of the bench's DDS ring (heli_bringup.bench.ring): ``python -m heli_bringup.bench.echo echo ...``
(its own module, so that running it does not import the ring twice)."""

import sys

from .ring import echo_hop

if __name__ == "__main__":  # "python -m heli_bringup.bench.echo echo ...": another process of the ring
    if sys.argv[1:2] != ["echo"] or len(sys.argv) != 8:
        sys.exit("usage: python -m heli_bringup.bench.echo echo SECONDS TOPIC_IN TOPIC_OUT KIND_IN KIND_OUT "
                 "LOOP_WRITER (run by heli bench)")
    echo_hop(float(sys.argv[2]), *sys.argv[3:7], sys.argv[7] == "1")
