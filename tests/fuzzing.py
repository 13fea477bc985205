"""Generated hostile inputs for every command, and the check that each is handled cleanly.

Used by ``tests/test_fuzz.py`` (a bounded number of examples in the suite) and by
``benchmarks/fuzz.py`` (many more).  The commands and their options are read from the CLI
itself, so a new command or option is fuzzed as soon as it exists; every option must have
a kind in :data:`KINDS` (a test fails otherwise), and each kind has pools of values:

* ``bad``: values no option of that kind accepts (garbage, markup, control characters,
  non-finite and absurd numbers, wrong units, work limits, unsafe output places,
  unreadable or hostile input files);
* ``any``: a mix of those and valid values.

Each generated command line has at least one ``bad`` value, so a clean run is a refusal
in one line with exit code 2, quickly, before any computation; :func:`run_clean` checks
exactly that, and that no file of the working folder was created, changed or removed.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import signal
import stat
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from hypothesis import strategies as st

# --------------------------------------------------------------------------- the CLI's options


def cli_options() -> dict[str, list[tuple[str, bool, bool, bool]]]:
    """command → [(option or argument name, is_flag, required, is_argument)]."""
    import typer

    from shimmylab.cli import app

    group = typer.main.get_command(app)
    out: dict[str, list[tuple[str, bool, bool, bool]]] = {}
    for name, command in sorted(group.commands.items()):  # type: ignore[attr-defined]
        params = []
        for p in command.params:
            is_argument = type(p).__name__.endswith("Argument")
            label = p.name if is_argument else p.opts[0]
            params.append((label, bool(getattr(p, "is_flag", False)), bool(p.required),
                           is_argument))
        out[name] = params
    return out


# Which kind of value each option takes.  Keys: "option" (all commands) or
# "command option" (one command).
KINDS: dict[str, str] = {
    "--V": "quantity", "--Fz": "quantity", "--t-end": "quantity", "--dt-out": "quantity",
    "--psi-threshold": "quantity", "--threshold": "quantity", "--r-link": "quantity",
    "--limit-axial": "quantity",
    "--limit-bending": "quantity", "--limit-torsion": "quantity",
    "stability-map --V": "range", "stability-map --Fz": "range", "hopf --V": "range",
    "sensitivity --V": "range", "damper --V": "range", "damper --Fz": "range",
    "diagram --V": "range", "diagram --Fz": "range", "stress-map --V": "range",
    "stress-map --Fz": "range", "continue --V": "range", "--phi": "range",
    "--c-psi": "range", "--amplitude": "range", "--direction": "range",
    "--envelope-V": "range", "--envelope-Fz": "range", "--range": "named_range",
    "report --Fz": "quantity",
    "--ntst": "int", "--workers": "int", "--top": "int",
    "--rtol": "float", "--gamma": "float", "--scatter": "float",
    "--x0": "assign", "--set": "assign", "--kick": "assign",
    "--param": "name", "--params": "name", "--model": "name", "--method": "name",
    "--states": "name", "--scales": "name", "--station": "name", "profile": "name",
    "models name": "name",
    "--gear": "gear_file", "gear": "gear_or_preset", "--table": "table_file",
    "--from": "branch_file", "spec_file": "spec_file",
    "--out": "out_file", "--plot": "plot_file",
    "scenario --out": "out_folder", "report --out": "out_folder",
    "paper --out": "out_folder", "demo --out": "out_folder",
    "--scheduler": "scheduler",
    "explore --port": "port", "explore --host": "host",
}


def kind_of(command: str, option: str) -> str | None:
    return KINDS.get(f"{command} {option}", KINDS.get(option))


# --------------------------------------------------------------------------- values
UNIVERSAL_BAD = [
    "[/]", "[bold red]x[/]", "\x1b[2Jx", "nan", "inf", "-inf", "1e999", "abc", "  ", "-",
    "x" * 5000, "\udcff", "１２", "1,,2", "::", "0x10", ";rm -rf", "$(id)", "%s%n",
]
BAD: dict[str, list[str]] = {
    "quantity": UNIVERSAL_BAD + ["1e300", "-1e300", "5 kg", "3 m/s/s/s",
                                 "12 parsecs", "1:2", "5e5000 N", "NaN kN"],
    "range": UNIVERSAL_BAD + ["1:250:999999999", "1:250:99999999999999999999", "5:1",
                              "1:2:3:4", "nan:3", "1:1e300", "0:0", "1:2:1", "1:2:-5",
                              "1 kg:2 kg", "1e-300:1e300", ":5"],
    "named_range": ["phi", "phi=", "nope=1:2", "phi=5:1", "phi=0deg:1e300deg", "[/]=1:2",
                    "=", "phi=nan:1"],
    "int": ["0", "-1", "99999999999999999999", "abc", "1.5", "nan", "1e9", "-99999999999"],
    "float": ["nan", "inf", "-1", "1e308", "abc", "-inf", "0x1p3"],
    "assign": ["psi=1e10", "x", "=", "psi==1", "psi=nan", "[/]=1", "psi=1,psi=2",
               "duration=1e9", "t=1e300,torsion_impulse=1", "psi=5 kg", "a=" + "9" * 400],
    "name": ["[/]", "nope", "\x1b[31mred", "x" * 3000, "V,V", "psi,psi", "1deg"],
    "scheduler": ["foo://", "tcp://127.0.0.1", "tls://", "garbage", "tcp://:8786",
                  "tcp://127.0.0.1:99999", "tcp://[::1", "http://127.0.0.1:0"],
    "port": ["-1", "70000", "abc", "1.5", "99999999999999999999", "nan", "65536"],
    "host": UNIVERSAL_BAD + ["999.1.1.1", "8.8.8.8", "example.invalid", "1.2.3"],
}
GOOD: dict[str, list[str]] = {
    "quantity": ["40", "150kN", "144 km/h", "0.5", "20", "1e-3"],
    "range": ["1:250:20", "10kN:700kN:20", "0.5:300", "5:150", "0deg:10deg"],
    "named_range": ["phi=0deg:10deg"],
    "int": ["2", "40", "1", "16"],
    "float": ["3", "1e-8", "0.5", "2"],
    "assign": ["psi=0.01", "duration=1s", "t=1s,torsion_impulse=5", "delta=1e-4"],
    "name": ["thota2009", "V", "V,Fz", "psi,delta", "swt", "taxi", "1deg,0.1deg"],
    "scheduler": [],
    "port": ["0"],
    "host": ["127.0.0.1"],
}


@dataclass
class Sandbox:
    """A working folder with files of a user that a run must never touch."""

    root: Path
    files: dict[str, str] = field(default_factory=dict)

    @classmethod
    def create(cls, root: Path) -> Sandbox:
        root.mkdir(parents=True, exist_ok=True)
        box = cls(root)
        (root / "userfile").write_text("user data\n")
        (root / "mydata").mkdir(exist_ok=True)
        (root / "mydata" / "precious.nc").write_text("precious\n")
        (root / "notes.toml").write_text("[gear]\nc_psi = 350\n")
        (root / "binary.toml").write_bytes(bytes(range(256)) * 8)
        (root / "deep.toml").write_text("x = " + "[" * 3000 + "]" * 3000 + "\n")
        (root / "deep_header.toml").write_text("[" + ".".join(["a"] * 2000) + "]\n")
        (root / "big.toml").write_text("# " + "x" * (5 << 20) + "\n")
        (root / "notnc.nc").write_text("this is not netCDF\n")
        (root / "table.csv").write_text("t [s],V [m/s],Fz [kN]\n0,10,150\n1,10,150\n")
        (root / "spec.toml").write_text('[sweep]\nanalysis = "stability"\n[fixed]\n'
                                        'Fz = "150 kN"\n[grid]\nV = "5:150:4"\n')
        fifo = root / "fifo"
        if not fifo.exists():
            os.mkfifo(fifo)
        (root / "zero.toml").symlink_to("/dev/zero")
        (root / "dir.toml").mkdir(exist_ok=True)
        return box

    def snapshot(self) -> dict[str, tuple[int, float, str]]:
        """path → (mode, mtime, content hash) of everything below the root."""
        out = {}
        for dirpath, dirnames, filenames in os.walk(self.root):
            for name in dirnames + filenames:
                p = Path(dirpath) / name
                st_ = p.lstat()
                digest = ""
                if stat.S_ISREG(st_.st_mode):
                    digest = hashlib.sha256(p.read_bytes()).hexdigest()
                out[str(p.relative_to(self.root))] = (st_.st_mode, st_.st_mtime, digest)
        return out


FILES_BAD = {
    "gear_file": ["missing.toml", "binary.toml", "deep.toml", "deep_header.toml", "big.toml",
                  "fifo", "zero.toml", "dir.toml", "/dev/zero", "", "userfile/x.toml"],
    "table_file": ["missing.csv", "binary.toml", "deep.toml", "fifo", "zero.toml", "dir.toml",
                   "userfile", "notes.toml"],
    "branch_file": ["notnc.nc:H1", "mydata:H1", "/dev/zero:H1", "fifo:H1", "missing.nc:H1",
                    "notnc.nc", ":", "binary.toml:x"],
    "spec_file": ["missing.toml", "binary.toml", "deep.toml", "deep_header.toml", "big.toml",
                  "fifo", "zero.toml", "dir.toml", "notes.toml"],
    "gear_or_preset": ["missing.toml", "binary.toml", "deep.toml", "fifo", "zero.toml", "[/]",
                       "nope"],
    "out_file": [".", "", "mydata", "userfile/x.nc", "x.txt", "/proc/x.nc", "a\udcff.bad",
                 "x" * 300 + ".nc"],
    "plot_file": [".", "", "mydata", "p.txt", "userfile/p.png", "/proc/p.png",
                  "x" * 300 + ".png"],
    "out_folder": [".", "", "mydata", "userfile", "..", "/", "/proc/x", "x" * 300],
}
FILES_GOOD = {
    "gear_file": ["notes.toml"], "table_file": ["table.csv"], "spec_file": ["spec.toml"],
    "gear_or_preset": ["thota2009", "notes.toml"], "out_file": ["result.nc"],
    "plot_file": ["plot.png"], "out_folder": ["new_folder"], "branch_file": [],
}


def gear_texts() -> st.SearchStrategy[str]:
    """TOML gear files with at least one bad entry."""
    from shimmylab.model.params import PARAM_SPECS

    keys = st.sampled_from(sorted(PARAM_SPECS))
    bad_value = st.sampled_from(['"nan"', '"1e999"', "-1.0", "1e300", "1e-300", '"5 kg"',
                                 '"[/]"', "true", "[1, 2]", "{a = 1}", '"x"', "5e-324",
                                 '"1 km"', "1.7e308"])
    good_value = st.sampled_from(["0.12", '"350 N m s/rad"', '"9 deg"', "0.3", "2.5"])
    entry = st.tuples(keys, st.one_of(bad_value, good_value)).map(lambda kv: f"{kv[0]} = {kv[1]}")
    bad_entry = st.tuples(keys, bad_value).map(lambda kv: f"{kv[0]} = {kv[1]}")
    top = st.sampled_from(['name = "[/]"', 'preset = "nope"', "unknown = 1", 'name = 5',
                           'model = "nope"', '[station]\nD = 1', '[[station]]\nname = "s"\n'
                           'D = "1e300 m"\nt = "1 mm"\nmaterial = "AISI 4340"',
                           '[[station]]\nname = "s"\nD = "100 mm"\nt = "60 mm"\n'
                           'material = "steel?"', '[material.x]\nE = "nan"', ""])
    return st.builds(
        lambda head, entries, bad, bom: ("\ufeff" if bom else "") + head + "\n[gear]\n"
        + "\n".join([*entries, bad]) + "\n",
        top, st.lists(entry, max_size=4), bad_entry, st.booleans())


def spec_texts() -> st.SearchStrategy[str]:
    """Sweep definitions with at least one bad entry."""
    analysis = st.sampled_from(['"stability"', '"summary"', '"nope"', "1", '"[/]"'])
    axis = st.sampled_from(['V = "1:250:1000000000"', 'V = "1:250:20000000"', 'V = "5:1:3"',
                            'V = []', 'V = ["nan"]', 'Fz = "1 kg:2 kg:3"', 'nope = "1:2:3"',
                            'V = "1:2:99999999999999999999"', 'V = "1:250:5"'])
    extra = st.sampled_from(["chunk = 0", "chunk = 99999999999999999999", "seed = -1",
                             'model = "nope"', "chunk = 1.5", ""])
    sample = st.sampled_from(["", "[sample]\nn = -5\nc_psi = { dist = \"uniform\", rel = 0.2 }",
                              "[sample]\nn = 1000000000\nc_psi = { dist = \"uniform\", "
                              "rel = 0.2 }", "[sample]\nn = 3\nc_psi = { dist = \"nope\" }"])
    return st.builds(lambda a, e, x, s: f"[sweep]\nanalysis = {a}\n{e}\n[grid]\n{x}\n{s}\n",
                     analysis, extra, axis, sample)


def table_texts() -> st.SearchStrategy[str]:
    rows = st.sampled_from(["t [s],V [m/s],Fz [N]\n0,1e300,0\n1,2,3\n",
                            "t,V,Fz\n0,nan,1\n1,2,3\n", "t,V,Fz\n0,1,2\n",
                            "t [parsec],V,Fz\n0,1,2\n1,2,3\n", "a,b,c\n1,2,3\n4,5,6\n",
                            "[scenario]\nt = [0, 1e9]\nV = [1, 2]\nFz = [0, 1]\n",
                            "t,V,Fz\n0,10,1e12\n1,10,1e12\n"])
    return rows


# --------------------------------------------------------------------------- command lines
@dataclass
class Case:
    command: str
    argv: list[str]
    files: dict[str, str] = field(default_factory=dict)  # name → text to write first


def _value(draw: Callable, kind: str, bad: bool, good: bool = False
           ) -> tuple[str, dict[str, str]]:
    """A value of ``kind``: with ``bad`` one no option of that kind accepts, with ``good``
    a valid one (where the kind has one), else either."""
    files: dict[str, str] = {}
    if good and not bad:
        pool = FILES_GOOD.get(kind, GOOD.get(kind, []))
        if pool:
            return draw(st.sampled_from(pool)), files
    if kind in FILES_BAD:
        if kind in ("gear_file", "gear_or_preset") and draw(st.booleans()):
            files["gen_gear.toml"] = draw(gear_texts())
            return "gen_gear.toml", files
        if kind == "spec_file" and draw(st.booleans()):
            files["gen_spec.toml"] = draw(spec_texts())
            return "gen_spec.toml", files
        if kind == "table_file" and draw(st.booleans()):
            text = draw(table_texts())
            name = "gen_table.toml" if text.startswith("[") else "gen_table.csv"
            files[name] = text
            return name, files
        return draw(st.sampled_from(FILES_BAD[kind])), files
    pool = BAD[kind] if bad or not GOOD[kind] else BAD[kind] + GOOD[kind]
    return draw(st.sampled_from(pool)), files


@st.composite
def cases(draw: Callable, commands: list[str] | None = None) -> Case:
    """A command line with at least one value no option of its kind accepts; in half of
    them every other value given is a valid one, so that a bad value anywhere must be
    caught before the command computes."""
    options = cli_options()
    name = draw(st.sampled_from(commands or sorted(options)))
    params = options[name]
    valued = [p for p in params if not p[1]]
    forced = draw(st.sampled_from(valued))
    argv: list[str] = [name]
    files: dict[str, str] = {}
    positional: list[str] = []
    rest_good = draw(st.booleans())
    for label, is_flag, required, is_argument in params:
        kind = kind_of(name, label)
        if is_flag:
            if draw(st.booleans()):
                argv.append(label)
            continue
        chosen = (label == forced[0]) or required or draw(st.integers(0, 3)) == 0
        if not chosen or kind is None:
            continue
        value, more = _value(draw, kind, bad=label == forced[0], good=rest_good)
        files.update(more)
        if is_argument:
            positional.append(value)
        else:
            argv += [label, value]
    return Case(name, argv[:1] + positional + argv[1:], files)


# --------------------------------------------------------------------------- the check
class Hang(BaseException):
    """The command took longer than the time limit (not an Exception: nothing in the
    command may catch it)."""


MEMORY_LIMIT = 6 << 30
"""Address space a generated input may use (bytes): a refused input allocates nothing
large, and an input that does fails with MemoryError instead of exhausting the machine."""


@contextlib.contextmanager
def _memory_limit(limit: int = MEMORY_LIMIT) -> Iterator[None]:
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    wanted = limit if hard == resource.RLIM_INFINITY else min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (wanted, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


@contextlib.contextmanager
def _time_limit(seconds: float) -> Iterator[None]:
    def expire(signum: int, frame: object) -> None:
        raise Hang(f"no answer within {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@dataclass
class Outcome:
    case: Case
    code: int | None
    out: str
    err: str
    seconds: float
    problem: str  # "" when clean


def run_clean(case: Case, box: Sandbox, limit_s: float = 20.0) -> Outcome:
    """Run ``case`` in ``box`` (as working folder) in this process; the outcome, with the
    problem found ("" if the run was clean: exit 2, one line on stderr starting with
    ``error:``, no traceback, nothing printed on stdout, within the limit, and every file
    of the box unchanged)."""
    from shimmylab.cli import main

    for name, text in case.files.items():
        (box.root / name).write_text(text, encoding="utf-8", errors="surrogateescape")
    before = box.snapshot()
    out, err = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    start = time.perf_counter()
    code: int | None = None
    problem = ""
    try:
        os.chdir(box.root)
        with _memory_limit(), _time_limit(limit_s), contextlib.redirect_stdout(out), \
                contextlib.redirect_stderr(err):
            code = main(list(case.argv))
    except Hang as exc:
        problem = str(exc)
    except BaseException as exc:  # anything escaping main is a failure of the contract
        problem = f"{type(exc).__name__} escaped main: {exc}"
    finally:
        os.chdir(cwd)
    seconds = time.perf_counter() - start
    lines = err.getvalue().splitlines()
    after = box.snapshot()
    for name in case.files:
        before.pop(name, None)
        after.pop(name, None)
    if not problem:
        if code != 2:
            problem = f"exit code {code}, expected 2"
        elif len(lines) != 1 or not lines[0].startswith("error: "):
            problem = f"stderr has {len(lines)} lines, expected one 'error: ...' line"
        elif "out of memory" in lines[0]:
            problem = "out of memory: a work limit is missing"
        elif "Traceback" in err.getvalue() or out.getvalue().strip():
            problem = "traceback or output on stdout"
        elif after != before:
            changed = sorted(set(after.items()) ^ set(before.items()))
            problem = f"files changed: {[c[0] for c in changed][:5]}"
    for name in case.files:
        with contextlib.suppress(OSError):
            (box.root / name).unlink()
    return Outcome(case, code, out.getvalue(), err.getvalue(), seconds, problem)
