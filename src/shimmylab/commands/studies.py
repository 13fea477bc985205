"""Study commands: operating scenarios, the damper study, sensitivities and sweeps.

Each command's body lives in a module of its own under :mod:`shimmylab.commands`; this
module only imports them so that they register on the CLI.
"""

from shimmylab.commands import damper, paper, report, scenario, sensitivity, sweep  # noqa: F401
