"""The one guard every text reader goes through: a size limit checked before reading, the encoding
found from the bytes, binary data refused, and nesting limits enforced before a JSON or YAML
document is built. Every failure is a PoseFileError naming the file, the line where there is one,
and the limit.

Limits (docs/file_formats.md, "Limits"):

- size: JSON, CSV and stream files up to 256 MiB; YAML up to 8 MiB (PyYAML needs about 150 bytes
  of memory and a few microseconds per byte of YAML; larger sets belong in JSON or CSV);
- encoding: UTF-8, with or without a byte-order mark, or UTF-16 / UTF-32 with a byte-order mark;
  NUL bytes and control characters other than tab, line feed and carriage return are refused as
  binary data;
- nesting: lists and mappings at most 16 deep (the deepest form handeye reads, a pose list with
  rotation matrices, needs 6); a YAML document whose aliases expand to more values than the file
  has characters is refused (an alias bomb).
"""

from __future__ import annotations

import codecs
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from ..errors import InvalidInputError, PoseFileError

MIB = 1 << 20


@dataclass(frozen=True)
class Limits:
    """What a text format may hold: its size in bytes and how deep lists and mappings nest."""

    name: str
    max_bytes: int
    max_depth: Optional[int] = None  #: None for flat formats (CSV, streams)
    remedy: str = "split it into smaller files"


#: The deepest form handeye reads needs 6 levels: {poses: [{robot: {rotation_matrix: [[...]]}}]}.
MAX_DEPTH = 16
JSON = Limits("JSON", 256 * MIB, MAX_DEPTH)
YAML = Limits("YAML", 8 * MIB, MAX_DEPTH, "PyYAML is slow and memory-hungry at this size; write the poses as "
              "JSON or CSV instead")
CSV = Limits("CSV", 256 * MIB)
STREAM = Limits("stream", 256 * MIB)

#: Byte-order marks and their codecs; UTF-32's come first, as its little-endian mark starts with UTF-16's.
BOMS = (
    (codecs.BOM_UTF32_LE, "utf-32"), (codecs.BOM_UTF32_BE, "utf-32"), (codecs.BOM_UTF8, "utf-8-sig"),
    (codecs.BOM_UTF16_LE, "utf-16"), (codecs.BOM_UTF16_BE, "utf-16"),
)
#: Characters no text file of ours holds: C0 controls but tab, LF and CR; DEL; C1 controls but NEL.
CONTROL = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f\x80-\x84\x86-\x9f]")
ENCODING_REMEDY = "save it as UTF-8 text (UTF-16 with a byte-order mark is read too)"


def _line_of(text: Union[str, bytes], offset: int) -> str:
    newline = b"\n" if isinstance(text, bytes) else "\n"
    return f"line {text.count(newline, 0, offset) + 1}"  # type: ignore[arg-type]


def _decode(path: str, raw: bytes) -> str:
    for bom, codec in BOMS:
        if raw.startswith(bom):
            try:
                return raw.decode(codec)
            except UnicodeDecodeError as exc:
                name = codec.removesuffix("-sig").upper()
                raise PoseFileError(path, "", f"starts with a {name} byte-order mark but is not {name} text (bad "
                                    f"data at byte {exc.start})", ENCODING_REMEDY) from None
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise PoseFileError(path, _line_of(raw, nul), f"holds a NUL byte (at byte {nul}): it is a binary file, or "
                            "UTF-16 text without a byte-order mark", ENCODING_REMEDY)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise PoseFileError(path, _line_of(raw, exc.start), f"is not UTF-8 text (byte 0x{raw[exc.start]:02x} at "
                            f"offset {exc.start}); is it a binary file?", ENCODING_REMEDY) from None


def read_text(path: Union[str, Path], limits: Limits) -> str:
    """The text of a file, after the size limit and the encoding checks (module docs)."""
    p = str(path)
    try:
        with open(p, "rb") as f:
            size = Path(p).stat().st_size
            if size > limits.max_bytes:
                raise _too_big(p, size, limits)
            raw = f.read(limits.max_bytes + 1)  # bounded, also for pipes and devices that report no size
    except OSError as exc:
        raise PoseFileError(p, "", f"cannot be read ({exc.strerror or exc})") from None
    if len(raw) > limits.max_bytes:
        raise _too_big(p, len(raw), limits)
    text = _decode(p, raw)
    bad = CONTROL.search(text)
    if bad is not None:
        raise PoseFileError(p, _line_of(text, bad.start()), f"holds the control character U+{ord(bad.group()):04X}, "
                            "which text files do not; is it a binary file?", ENCODING_REMEDY)
    return text


def size_text(n: float) -> str:
    """A file size in words: "4.0 MiB", "2.3 kB"."""
    return f"{n / MIB:.1f} MiB" if n >= MIB else f"{n / 1000:.1f} kB"


def limit_text(n: int) -> str:
    """A size limit in words: "256 MiB", or "1000-byte" below a MiB."""
    return f"{n // MIB} MiB" if n % MIB == 0 else f"{n}-byte"


def _too_big(path: str, size: int, limits: Limits) -> PoseFileError:
    return PoseFileError(path, "", f"is {size_text(size)}, over the {limit_text(limits.max_bytes)} limit for "
                         f"{limits.name} files", limits.remedy)


def _too_deep(path: str, where: str, max_depth: int) -> PoseFileError:
    return PoseFileError(path, where, f"nests lists and mappings more than {max_depth} deep, deeper than any "
                         "handeye file format needs (at most 6)", "remove the extra brackets")


# -- JSON ---------------------------------------------------------------------------------------------

#: A JSON string literal (the unrolled-loop form, linear time).
_JSON_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"', re.S)
_BRACKET_STEP = np.zeros(256, dtype=np.int8)
_BRACKET_STEP[[ord("["), ord("{")]] = 1
_BRACKET_STEP[[ord("]"), ord("}")]] = -1
_CHUNK = 1 << 22


def _json_depth_exceeded(text: str, max_depth: int) -> Optional[int]:
    """The offset where the brackets outside strings first nest deeper than max_depth, or None."""
    if text.count("[") + text.count("{") <= max_depth:
        return None
    # Blank out string contents (same length, so offsets stay), then a running sum of the brackets.
    body = _JSON_STRING.sub(lambda m: '"' + " " * (len(m.group()) - 2) + '"', text)
    codes = np.frombuffer(body.encode("ascii", "replace"), dtype=np.uint8)
    depth = 0
    for start in range(0, len(codes), _CHUNK):
        running = np.cumsum(_BRACKET_STEP[codes[start:start + _CHUNK]], dtype=np.int64) + depth
        over = np.flatnonzero(running > max_depth)
        if over.size:
            return start + int(over[0])
        depth = int(running[-1]) if running.size else depth
    return None


def parse_json(text: str, path: str, limits: Optional[Limits] = None, where: str = "") -> Any:
    """A JSON document, after the nesting limit (`limits`, default JSON's); syntax errors name the
    line (within `where`, e.g. a column holding JSON text)."""
    def at(line: str) -> str:
        return f"{where}, {line}" if where else line

    limits = limits or JSON
    max_depth = limits.max_depth if limits.max_depth is not None else MAX_DEPTH
    deep = _json_depth_exceeded(text, max_depth)
    if deep is not None:
        raise _too_deep(path, at(_line_of(text, deep)), max_depth)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise PoseFileError(path, at(f"line {exc.lineno}"), f"is not valid JSON ({exc.msg})") from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise PoseFileError(path, where, f"is not valid JSON ({exc})") from None


def load_json(path: Union[str, Path], limits: Optional[Limits] = None) -> Any:
    """The parsed JSON document of a file, through every check above (`limits`: default JSON's)."""
    limits = limits or JSON
    return parse_json(read_text(path, limits), str(path), limits)


# -- YAML ---------------------------------------------------------------------------------------------

YAML_INSTALL_HINT = 'install it with `pip install pyyaml` (the "vision" and "ros" extras include it)'


def yaml_module(what: str) -> Any:
    """The yaml module (imported on demand: `import handeye` does not need it), or an
    InvalidInputError saying how to install it."""
    try:
        import yaml  # imported lazily on purpose
    except ImportError:
        raise InvalidInputError(f"{what} needs PyYAML to read YAML files; {YAML_INSTALL_HINT}") from None
    return yaml


class _LimitExceeded(Exception):
    """Raised inside the YAML composer; turned into a PoseFileError by parse_yaml."""

    def __init__(self, line: int, problem: str) -> None:
        super().__init__(problem)
        self.line = line


def _limited_loader(yaml: Any, base: Any, max_depth: int) -> Any:
    """A subclass of the (pure-Python) loader `base` whose composer stops at max_depth nested
    collections, before its recursion goes deeper, and notes whether the document uses aliases."""

    class Limited(base):
        def __init__(self, stream: Any) -> None:
            super().__init__(stream)
            self.depth = 0
            self.used_aliases = False

        def compose_node(self, parent: Any, index: Any) -> Any:
            if self.check_event(yaml.AliasEvent):
                self.used_aliases = True
                return super().compose_node(parent, index)
            nested = self.check_event(yaml.SequenceStartEvent, yaml.MappingStartEvent)
            if nested and self.depth >= max_depth:
                raise _LimitExceeded(self.peek_event().start_mark.line + 1, "depth")
            self.depth += nested
            try:
                return super().compose_node(parent, index)
            finally:
                self.depth -= nested

    return Limited


def _expands_beyond(node: Any, cap: int) -> bool:
    """Whether a composed YAML node graph, aliases followed, has more than cap nodes (iterative,
    stops at cap: aliases can make it exponential or cyclic)."""
    stack, count = [node], 0
    while stack:
        n = stack.pop()
        count += 1
        if count > cap:
            return True
        value = n.value
        if isinstance(value, list):
            for item in value:
                stack.extend(item if isinstance(item, tuple) else (item,))
    return False


def syntax_error(path: str, exc: Exception) -> PoseFileError:
    """A PyYAML error as a PoseFileError naming the file and the line."""
    mark = getattr(exc, "problem_mark", None)
    where = f"line {mark.line + 1}" if mark is not None else ""
    problem = getattr(exc, "problem", None) or (str(exc).splitlines() or [type(exc).__name__])[0]
    return PoseFileError(path, where, f"is not valid YAML ({problem})")


def parse_yaml(text: str, path: str, what: str = "reading YAML files", loader: Any = None,
               limits: Optional[Limits] = None) -> Any:
    """A YAML document (PyYAML's safe loader, or `loader`, a subclass of yaml.SafeLoader) within
    the nesting and alias limits (`limits`, default YAML's); errors name the line."""
    yaml = yaml_module(what)
    limits = limits or YAML
    max_depth = limits.max_depth if limits.max_depth is not None else MAX_DEPTH
    reader = _limited_loader(yaml, loader or yaml.SafeLoader, max_depth)(text)
    try:
        node = reader.get_single_node()
        if node is None:
            return None
        if reader.used_aliases and _expands_beyond(node, len(text) + 16):
            raise PoseFileError(path, "", f"has YAML aliases that expand to more than {len(text) + 16} values, more "
                                "than its size holds (an alias bomb?)", "write the values out instead of aliases")
        return reader.construct_document(node)
    except _LimitExceeded as exc:
        raise _too_deep(path, f"line {exc.line}", max_depth) from None
    except yaml.YAMLError as exc:
        raise syntax_error(path, exc) from None
    except (ValueError, OverflowError) as exc:  # a scalar PyYAML cannot convert (a 5000-digit int, a bad date)
        raise PoseFileError(path, "", f"is not valid YAML ({type(exc).__name__}: {exc})") from None
    finally:
        reader.dispose()


def load_yaml(path: Union[str, Path], what: str = "reading YAML pose files", loader: Any = None) -> Any:
    """The parsed YAML document of a file, through every check above."""
    yaml_module(what)  # the install hint before any reading
    return parse_yaml(read_text(path, YAML), str(path), what, loader, YAML)
