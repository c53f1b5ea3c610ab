"""``heli bench``: how close the project is to what the machine it runs on allows (reports; asserts nothing).

Every figure comes from a real run (:mod:`.runs`): graphs through the orchestrator (real processes, real
DDS), the plant's and the nodes' own /diagnostics, CPU from /proc, the controller timed in the batch loop,
and the recorder's bag against the publishers' own counts; :mod:`.ring` times DDS itself, :mod:`.soak` runs
for minutes, :mod:`.targets` says what is met and :mod:`.report` prints it.
"""

from .report import table
from .runs import run_bench
from .soak import soak, soak_table
from .targets import verdicts

__all__ = ["run_bench", "table", "verdicts", "soak", "soak_table"]
