"""Shared pieces of the fuzz tests (tests/test_fuzz_*.py, marked `fuzz`): the example budget, the
count of inputs each target received, and hypothesis strategies for malformed files.

Budget: every fuzz test runs a fixed, derandomized number of examples (the same inputs on every
run), scaled by the environment variable HANDEYE_FUZZ_SCALE (default 1, about 30 s for all of
them). A longer run: `HANDEYE_FUZZ_SCALE=20 pytest -m fuzz tests`, or
`python benchmarks/fuzz.py`, which also records the count of inputs in docs/results.md.

Counts: when HANDEYE_FUZZ_LOG names a file, the session writes {target: inputs} to it as JSON.
"""

from __future__ import annotations

import json
import os
import re
import warnings
from collections import Counter, defaultdict
from typing import Any, Callable, Dict, Optional

import handeye
import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

SCALE = float(os.environ.get("HANDEYE_FUZZ_SCALE", "1"))
#: Inputs per target in this session, and per target how each ended (read, or the refusal's
#: message without its numbers and names), written out by conftest.py's session hook.
COUNTS: Counter = Counter()
OUTCOMES: Dict[str, Counter] = defaultdict(Counter)


def budget(examples: int) -> settings:
    """Hypothesis settings for a fuzz test: `examples` times HANDEYE_FUZZ_SCALE, derandomized."""
    return settings(max_examples=max(1, int(round(examples * SCALE))), derandomize=True, deadline=None,
                    database=None, print_blob=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much, HealthCheck.large_base_example])


def write_counts() -> None:
    path = os.environ.get("HANDEYE_FUZZ_LOG")
    if path and COUNTS:
        with open(path, "w", encoding="utf-8") as f:
            json.dump({"scale": SCALE, "counts": dict(sorted(COUNTS.items())),
                       "outcomes": {k: dict(v.most_common()) for k, v in sorted(OUTCOMES.items())}}, f, indent=1)


def outcome(target: str, call: Callable[[], Any], names: str = "") -> Any:
    """Runs one input: a HandEyeError (whose message must contain `names`, e.g. the file) is the
    expected refusal and gives None; anything else that is raised fails the test; a result is
    returned for the caller's checks."""
    try:
        with warnings.catch_warnings():
            # A complex value dropped to its real part, or numpy overflowing into inf or NaN, is a
            # silent wrong answer in the making: an error here.
            warnings.simplefilter("error", np.exceptions.ComplexWarning)
            warnings.simplefilter("error", RuntimeWarning)
            result = call()
    except handeye.HandEyeError as exc:
        # An InternalError is a HandEyeError too, but a bug, not a refusal.
        assert not isinstance(exc, handeye.InternalError), f"{target}: {exc}"
        assert names in str(exc), f"the error does not name {names!r}: {exc}"
        record(target, str(exc).replace(names, "") if names else str(exc))
        return None
    record(target)
    return result


def record(target: str, refusal: Optional[str] = None) -> None:
    """Counts one input of a target: read (no refusal), or refused with that message."""
    COUNTS[target] += 1
    OUTCOMES[target]["read" if refusal is None else _kind(refusal)] += 1


def _kind(message: str) -> str:
    """A refusal's message with numbers, quoted text and file names blanked: its kind."""
    text = re.sub(r"'[^']*'|\"[^\"]*\"|\S*/\S*|\d+(\.\d+)?", "#", message)
    return re.sub(r"\s+", " ", text)[:70]


# -- malformed bytes -----------------------------------------------------------------------------------

NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
#: What a number may be replaced by: specials, extremes, other types, syntax.
SPECIALS = [b"NaN", b"nan", b"Infinity", b"-Infinity", b".inf", b"-.inf", b"1e999", b"-1e999", b"1e308", b"5e-324",
            b"0", b"-0.0", b"9" * 5000, b"1e-400", b"0x1F", b"1_000", b"true", b"null", b"~", b'"x"', b"[]", b"{}",
            b"[[[[1]]]]", b"*a", b"&a 1", b"!!binary AAAA", b"'", b'"', b"#", b",", b":", b"\n", b"\t", b"\\u0000",
            b"\"\\ud800\""]
#: Whole-file encodings a user's editor may produce.
ENCODINGS = ["utf-8-sig", "utf-16", "utf-16-le", "utf-16-be", "utf-32", "latin-1", "cp1252"]


@st.composite
def mutated(draw: Callable, base: bytes) -> bytes:
    """A valid file with 1-4 edits: flipped bits, truncation, repeated or deleted spans, swapped
    numbers, a number replaced by a special token, inserted bytes, or deep brackets."""
    data = bytearray(base)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "truncate", "repeat", "delete", "swap", "special", "special", "insert",
                                   "nest"]))
        n = len(data)
        i = draw(st.integers(0, n))
        j = draw(st.integers(i, min(n, i + 400)))
        if op == "flip" and n:
            data[min(i, n - 1)] ^= 1 << draw(st.integers(0, 7))
        elif op == "truncate":
            del data[i:]
        elif op == "repeat":
            data[j:j] = bytes(data[i:j]) * draw(st.sampled_from([1, 2, 10, 200]))
        elif op == "delete":
            del data[i:j]
        elif op in ("swap", "special"):
            numbers = list(NUMBER.finditer(bytes(data)))
            if not numbers:
                continue
            a = numbers[draw(st.integers(0, len(numbers) - 1))]
            if op == "special":
                data[a.start():a.end()] = draw(st.sampled_from(SPECIALS))
            else:
                b = numbers[draw(st.integers(0, len(numbers) - 1))]
                first, second = sorted((a, b), key=lambda m: m.start())
                if first.start() != second.start():
                    data[second.start():second.end()] = first.group()
                    data[first.start():first.end()] = second.group()
        elif op == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=16))
        elif op == "nest":
            k = draw(st.sampled_from([17, 200, 20000]))
            data[i:i] = b"[" * k + (b"]" * k if draw(st.booleans()) else b"")
    return bytes(data)


@st.composite
def reencoded(draw: Callable, base: bytes) -> bytes:
    """The valid file in another encoding (with or without a byte-order mark)."""
    codec = draw(st.sampled_from(ENCODINGS))
    try:
        return base.decode("utf-8").encode(codec)
    except UnicodeError:  # a binary format, or a character the codec lacks
        return base


@st.composite
def numbers_changed(draw: Callable, base: bytes) -> bytes:
    """A valid file with 1-3 of its numbers replaced by specials (NaN, 1e999, a 5000-digit
    integer, another type...): mostly still parseable, so the readers' value checks run."""
    data = bytearray(base)
    for _ in range(draw(st.integers(1, 3))):
        numbers = list(NUMBER.finditer(bytes(data)))
        if not numbers:
            break
        m = numbers[draw(st.integers(0, len(numbers) - 1))]
        data[m.start():m.end()] = draw(st.sampled_from(SPECIALS[:22]))
    return bytes(data)


def malformed(base: bytes) -> st.SearchStrategy:
    """Random bytes, an empty file, a mutated or re-encoded valid file, or both."""
    return st.one_of(
        st.binary(max_size=600),
        st.just(b""),
        mutated(base), mutated(base), mutated(base),
        numbers_changed(base), numbers_changed(base),
        reencoded(base),
        reencoded(base).flatmap(mutated),
    )


# -- adversarial structures ------------------------------------------------------------------------------

#: Scalars of every type JSON and YAML hold, with the extremes.
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**70), 2**70), st.sampled_from([10**400, -(10**400)]),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, 1e308, -1e308, 5e-324, 1.0]),
    st.text(max_size=8), st.sampled_from(["m", "mm", "eye_in_hand", "eye_to_hand", "xyzw", "wxyz", "data", "1.5"]),
)


def matrices(rows: int = 4, cols: int = 4) -> st.SearchStrategy:
    """rows x cols lists of numbers: identity-like with special entries, or any floats."""
    special = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, 1.0, 1e308, -1e308]),
                        SCALARS)
    return st.lists(st.lists(special, min_size=cols, max_size=cols), min_size=rows, max_size=rows)


def values(keys: Any = None) -> st.SearchStrategy:
    """Nested lists and mappings (keys from `keys`, a strategy, or any text) around scalars and
    matrices, at most a few levels deep."""
    leaves = st.one_of(SCALARS, matrices(), st.lists(matrices(), max_size=3))
    key = keys if keys is not None else st.text(max_size=6)
    return st.recursive(leaves, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                        st.dictionaries(key, inner, max_size=4)), max_leaves=12)


def documents(keys: Dict[str, st.SearchStrategy], key_names: Any = None) -> st.SearchStrategy:
    """A mapping with some of `keys` (each with its strategy, or any value) and sometimes others."""
    fields = {k: st.one_of(v, values(key_names)) for k, v in keys.items()}
    return st.fixed_dictionaries({}, optional=fields).flatmap(
        lambda d: st.dictionaries(st.text(max_size=5), values(key_names), max_size=2).map(lambda extra: {**extra, **d}))


@st.composite
def nested(draw: Callable, inner: bytes = b"1") -> bytes:
    """Brackets nested about the format's limit (16) or far beyond it, around a value."""
    depth = draw(st.sampled_from([15, 16, 17, 40, 3000, 100000]))
    opener, closer = draw(st.sampled_from([(b"[", b"]"), (b'{"a": ', b"}"), (b"{a: ", b"}")]))
    return opener * depth + inner + closer * depth * draw(st.sampled_from([1, 1, 0]))


def dumps_json(doc: Any) -> bytes:
    """JSON text as Python writes it (NaN and Infinity included, as json.dumps does)."""
    return json.dumps(doc).encode()


def dumps_yaml(doc: Any) -> bytes:
    import yaml

    return yaml.safe_dump(doc, default_flow_style=None).encode()
