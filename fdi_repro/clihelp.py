"""The long help texts of the ``fdi-repro`` command (epilogs of its subcommands).

Kept apart from :mod:`fdi_repro.cli` so the parser stays short; nothing here imports a
numerical library at module level, so ``fdi-repro --help`` stays fast.
"""

from __future__ import annotations

__all__ = ["SCENARIO_HELP", "axes_help"]

#: The scenario grammar, as ``fdi-repro montecarlo --help`` prints it.
SCENARIO_HELP = """\
scenarios (one per argument; quote them in the shell):
  nominal                       no fault
  R*1.5                         R -> 1.5 R at the default fault time (840 s)
  R*1.5@300                     a step at 300 s
  R*1.5@840~300                 a linear drift over 300 s from 840 s
  R*1.5@840..900                intermittent: back to nominal at 900 s
  R*1.25+Kp*0.75                a joint fault
  R*1.5@600..800+Kp*0.75@900    one fault after the other
  conditions after commas:      noise*S, dither*S (variance scales), reference=R,
                                reference=R@T (a step), load=L[@T] (load torque, N m),
                                da_bits=B (D/A resolution), duration=D [s],
                                model=P*F[:P*F...] (schemes fitted on a wrong model)
  e.g. nominal,noise*3   R*1.5,reference=0.4,dither*0.5   Kp*0.75,load=0.005@600
parameters: Km Kb L R J Kf (motor), Kp Ti sensor_gain actuator_gain (loop); factors > 0 and
!= 1; times in seconds inside the run; '×' is read as '*'.  A Monte Carlo runs every
scenario for the set-up's 1200 s (duration= is for single runs).
suite files (--suite FILE, TOML):
  scenarios = ["nominal", "R*1.5@840~300"]      and/or   [[scenario]] spec = "..." name = "..."
  optional: name = "...", fault_time = 840 (faults without @T), seed = 7 (base seed)
"""


def axes_help() -> str:
    """The epilog of ``fdi-repro readings --help``: every axis and its values."""
    import textwrap

    from .studies.readingaxes import AXES

    lines = ["axes and their values (the first is the default; --axes NAME=V1,V2 picks some):"]
    for a in AXES.values():
        lines += textwrap.wrap(
            ", ".join(a.keys),
            width=88,
            initial_indent=f"  {a.name:<16} ",
            subsequent_indent=" " * 19,
            break_on_hyphens=False,
        )
    return "\n".join(lines)
