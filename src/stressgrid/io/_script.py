"""LAMMPS and LIGGGHTS input scripts, read as LAMMPS reads them for what stressgrid needs:
``&`` continuations, ``#`` comments, ``include`` (followed), ``variable`` definitions of the
simple styles (``equal``, ``string``, ``index``, ``loop``, ``world``, ``universe``: their first
value), ``${name}`` / ``$x`` substitution and ``v_name`` arguments. Commands whose values need
LAMMPS itself (formulas of other variables, per-atom variables) are kept as text and reported
where they matter.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from ..errors import InputError

__all__ = ["commands", "ScriptCommand"]

_SUBST = re.compile(r"\$\{([^}]+)\}|\$([A-Za-z0-9_])")
_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


class ScriptCommand(tuple):
    """``(path, line, words)`` of one command, after substitution."""

    @property
    def path(self):
        return self[0]

    @property
    def line(self):
        return self[1]

    @property
    def words(self):
        return self[2]


def _strip_comment(text):
    out, quote = [], None
    for ch in text:
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            break
        out.append(ch)
    return "".join(out)


def _value(words):
    """The first value of a simple variable definition (None when LAMMPS must evaluate it)."""
    if len(words) < 4:
        return None
    style = words[2]
    if style in ("index", "loop", "world", "universe", "string", "getenv", "file"):
        return words[3] if style not in ("getenv", "file") else None
    if style == "equal":
        text = " ".join(words[3:]).strip("\"'")
        return text if _NUMBER.match(text) else None
    return None


def commands(path, variables=None, _seen=None):
    """The commands of a script (``include`` files in place), each a ScriptCommand."""
    p = Path(path)
    variables = {} if variables is None else variables
    seen = set() if _seen is None else _seen
    key = p.resolve()
    if key in seen:
        raise InputError(f"{p}: the script includes itself (through include)")
    seen.add(key)
    try:
        text = p.read_text(errors="replace")
    except OSError as exc:
        raise InputError(f"{p}: cannot read the input script ({exc})") from None
    out = []
    pending, start = "", 0
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.rstrip()
        if not pending:
            start = n
        if line.endswith("&"):
            pending += line[:-1] + " "
            continue
        line = _strip_comment(pending + line)
        pending = ""

        def sub(m):
            name = m.group(1) or m.group(2)
            return variables.get(name, m.group(0))
        line = _SUBST.sub(sub, line)
        words = [w.strip("\"'") for w in re.findall(r"\"[^\"]*\"|'[^']*'|\S+", line)]
        if not words:
            continue
        if words[0] == "fix" and "gravity" in words[:4]:      # v_name magnitudes and components
            words = [variables.get(w[2:], w) if w.startswith("v_") else w for w in words]
        if words[0] == "variable" and len(words) >= 3 and words[1] not in variables:
            value = _value(words)
            if value is not None:
                variables[words[1]] = value
        if words[0] == "include" and len(words) >= 2:
            target = Path(words[1])
            if not target.is_absolute():
                near = p.parent / target
                target = near if near.exists() or not target.exists() else target
            if not target.exists():
                raise InputError(f"{p}, line {start}: include {words[1]}: no such file "
                                 f"(looked beside the script)")
            out.extend(commands(target, variables, seen))
            continue
        out.append(ScriptCommand((p, start, words)))
    seen.discard(key)
    return out


def gravity(cmds, where):
    """The acceleration of the script's ``fix ... gravity`` (script units) as a 3-vector:
    ``None`` when there is none; an InputError when its values need LAMMPS to evaluate."""
    g = None
    for path, line, w in cmds:
        if len(w) >= 5 and w[0] == "fix" and w[3] == "gravity":
            try:
                mag = float(w[4])
                style = w[5] if len(w) > 5 else ""
                if style == "vector":
                    d = [float(v) for v in w[6:9]]
                elif style == "chute":          # angle from the -z axis, in the x-z plane
                    a = math.radians(float(w[6]))
                    d = [math.sin(a), 0.0, -math.cos(a)]
                elif style == "spherical":      # phi, theta: LAMMPS's angles in degrees
                    phi, theta = math.radians(float(w[6])), math.radians(float(w[7]))
                    d = [math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi),
                         math.cos(theta)]
                else:
                    raise ValueError
                if len(d) != 3:
                    raise ValueError
            except (ValueError, IndexError):
                raise InputError(f"{path}, line {line}: cannot read the gravity fix "
                                 f"{' '.join(w)!r} (expected fix ID group gravity g vector x y "
                                 f"z, chute angle or spherical phi theta with numbers; give "
                                 f"{where} instead)") from None
            norm = sum(v * v for v in d) ** 0.5
            if norm == 0:
                raise InputError(f"{path}, line {line}: the gravity fix has a zero direction")
            g = [mag * v / norm for v in d]
    return g
