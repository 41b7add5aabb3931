"""The MAVLink shell (``SERIAL_CONTROL`` to ``SERIAL_CONTROL_DEV_SHELL``): QGroundControl's MAVLink
console, MAVSDK's ``shell``, ``mavlink_shell.py``.

Bytes typed by the client arrive in ``SERIAL_CONTROL.data``; the shell echoes them, runs each
line as PX4's shell would, and answers with its output followed by the prompt, in chunks of at
most 70 bytes (:func:`shell_chunks`). The commands PX4 users type in SITL, printed in PX4's
formats (``systemcmds/ver``, ``systemcmds/param``):

* ``ver all`` (and ``ver hw``, ``git``, ``bdate``, ``uri``, ``gcc``, ``px4guid``, ``mcu``);
* ``param show [-c] [PATTERN]`` (a trailing ``*`` is a wildcard), ``param set NAME VALUE``;
* ``help``. Anything else: ``<cmd>: command not found``.
"""

from __future__ import annotations

import fnmatch
import platform
from collections.abc import Callable

from uasnav.errors import ConfigError
from uasnav.sim.px4_params import ParamStore, ParamType

PROMPT = "pxh> "
CHUNK_BYTES = 70
MAX_LINE = 256
MAX_OUTPUT_BYTES = 64 * 1024
SITL_BOARD = "PX4_SITL"
ZERO_HASH = "0" * 40


def _release(version: tuple[int, int, int]) -> int:
    """PX4's firmware word: major << 24 | minor << 16 | patch << 8 | 0xFF (a release)."""
    major, minor, patch = version
    return (major << 24) | (minor << 16) | (patch << 8) | 0xFF


def _os_version() -> tuple[int, int, int]:
    numbers = []
    for part in platform.release().split("-")[0].split(".")[:3]:
        digits = "".join(ch for ch in part if ch.isdigit())
        numbers.append(int(digits) if digits else 0)
    while len(numbers) < 3:
        numbers.append(0)
    return numbers[0], numbers[1], numbers[2]


class Shell:
    """One shell session (see the module docstring). ``version`` is the reported PX4 release."""

    def __init__(
        self,
        params: ParamStore,
        *,
        version: tuple[int, int, int],
        on_param_set: Callable[[str, float], None] | None = None,
    ) -> None:
        self.params = params
        self.version = version
        self.on_param_set = on_param_set
        self._line = ""

    def feed(self, data: bytes) -> bytes:
        """The shell's answer to ``data`` (the echo, each line's output, the prompt)."""
        out: list[str] = []
        for char in data.decode("utf-8", errors="replace"):
            if char == "\0":
                continue
            if char in "\r\n":
                out.append("\r\n")
                line, self._line = self._line.strip(), ""
                if line:
                    out.append(self.run(line))
                out.append(PROMPT)
            elif char in "\x08\x7f":
                self._line = self._line[:-1]
            elif char == "\x03":  # Ctrl-C
                self._line = ""
                out.append("^C\r\n" + PROMPT)
            elif len(self._line) < MAX_LINE:
                self._line += char
                out.append(char)
        return "".join(out).encode("utf-8", errors="replace")[:MAX_OUTPUT_BYTES]

    def run(self, line: str) -> str:
        """One command line's output (lines end ``\\n``, as PX4 prints them)."""
        words = line.split()
        command, args = words[0], words[1:]
        if command == "ver":
            return self._ver(args)
        if command == "param":
            return self._param(args)
        if command == "help":
            return "Builtin Commands:\n  help\n  param\n  ver\n"
        return f"{command}: command not found\n"

    def _ver(self, args: list[str]) -> str:
        if not args:
            return "Error, not enough parameters.\nUsage: ver <command>\n  hw, mcu, git, bdate, gcc, px4guid, uri, all\n"
        what = args[0]
        show_all = what == "all"
        lines: list[str] = []
        if show_all or what == "hw":
            lines.append(f"HW arch: {SITL_BOARD}")
        if show_all or what == "git":
            word = _release(self.version)
            lines.append(f"PX4 git-hash: {ZERO_HASH}")
            lines.append("PX4 version: Release {}.{}.{} ({})".format(*self.version, word))
            if show_all:
                lines.append("PX4 git-branch: uasnav-sim")
            os_version = _os_version()
            lines.append(f"OS: {platform.system() or 'Linux'}")
            lines.append("OS version: Release {}.{}.{} ({})".format(*os_version, _release(os_version)))
            lines.append(f"OS git-hash: {ZERO_HASH}")
        if show_all or what == "bdate":
            lines.append("Build datetime: Jan  1 2025 00:00:00")
        if show_all or what == "uri":
            lines.append("Build uri: localhost")
        if show_all:
            lines.append("Build variant: default")
        if show_all or what == "gcc":
            lines.append(f"Toolchain: {platform.python_implementation()}, {platform.python_version()}")
        if show_all or what == "px4guid":
            lines.append("PX4GUID: " + "0" * 36)
        if show_all or what == "mcu":
            lines.append("UNKNOWN MCU")
        if not lines:
            return "ERROR [ver] unknown command\n"
        return "\n".join(lines) + "\n"

    def _param(self, args: list[str]) -> str:
        if not args:
            return "usage: param show [-c] [<filter>] | param set <name> <value>\n"
        if args[0] == "show":
            return self._param_show(args[1:])
        if args[0] == "set" and len(args) >= 3:
            name, text = args[1], args[2]
            try:
                value = float(text)
                self.params.set(name, value)
            except ValueError:
                return f"ERROR [param] Parameter {name}: value {text!r} is not a number\n"
            except ConfigError as error:
                return f"ERROR [param] {error}\n"
            if self.on_param_set is not None:
                self.on_param_set(name, self.params.get(name))
            return ""
        return f"ERROR [param] unknown param command {args[0]!r}\n"

    def _param_show(self, args: list[str]) -> str:
        changed_only = "-c" in args
        patterns = [a for a in args if not a.startswith("-")]
        pattern = patterns[0] if patterns else "*"
        lines = ["Symbols: x = used, + = saved, * = unsaved"]
        shown = 0
        total = 0
        from uasnav.sim.px4_params import param_spec

        for index, spec, value in self.params:
            total += 1
            if not fnmatch.fnmatchcase(spec.name, pattern):
                continue
            is_default = value == param_spec(spec.name).default
            if changed_only and is_default:
                continue
            shown += 1
            text = f"{int(value)}" if spec.type is ParamType.INT32 else f"{value:.4f}"
            mark = " " if is_default else "*"  # nothing is saved to disk: changes are unsaved
            lines.append(f"x {mark} {spec.name} [{index},{index}] : {text}")
        lines.append("")
        lines.append(f" {total}/{total} parameters used.")
        return "\n".join(lines) + "\n"


def shell_chunks(output: bytes) -> list[bytes]:
    """The output cut into ``SERIAL_CONTROL`` payloads of at most :data:`CHUNK_BYTES`."""
    return [output[i : i + CHUNK_BYTES] for i in range(0, len(output), CHUNK_BYTES)]


__all__ = ["CHUNK_BYTES", "PROMPT", "Shell", "shell_chunks"]
