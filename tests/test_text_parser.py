"""The vectorised block parser: every layout, exact round trips, and located errors."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import stressgrid as sg
from stressgrid.io._text import parse_block

LAYOUTS = {
    "single": lambda row: " ".join(row),
    "trailing": lambda row: " ".join(row) + " ",
    "tabs": lambda row: "\t".join(row),
    "runs": lambda row: "  " + "   ".join(row) + "  ",
    "crlf": lambda row: " ".join(row) + "\r",
}


@settings(max_examples=40, deadline=None)
@given(a=arrays(np.float64, st.tuples(st.integers(1, 30), st.integers(1, 8)),
                elements=st.floats(allow_nan=False, allow_infinity=False, width=64)),
       layout=st.sampled_from(sorted(LAYOUTS)), final_newline=st.booleans())
def test_round_trip_exact(a, layout, final_newline):
    text = "\n".join(LAYOUTS[layout](["%.17g" % v for v in row]) for row in a)
    data = (text + ("\n" if final_newline else "")).encode()
    got = parse_block(data, a.shape[1], "mem", 1)
    np.testing.assert_array_equal(got, a)


def test_nan_and_inf():
    got = parse_block(b"1 -nan 3 \n4 nan inf \n-inf 5 6 \n", 3, "mem", 1)
    assert np.isnan(got[0, 1]) and np.isnan(got[1, 1])
    assert got[1, 2] == np.inf and got[2, 0] == -np.inf


@pytest.mark.parametrize("data, message", [
    (b"1 2 3\n4 5\n", r"mem, line 11: found 2 fields \(expected 3 fields \(a b c\)\)"),
    (b"1 2 3\n\n4 5 6\n", r"mem, line 11: found an empty line"),
    (b"1 2 3\n4 5 x6\n", r"mem, line 11, column 3: field 'x6' is not a number \(expected a "
                         r"number in column 3 \(c\)\)"),
    (b"1 2 3 4\n", r"mem, line 10: found 4 fields"),
])
def test_errors_are_located(data, message):
    with pytest.raises(sg.ReadError, match=message):
        parse_block(data, 3, "mem", 10, names=["a", "b", "c"])


def test_arrow_parse_matches_python_floats_and_names_odd_tokens():
    """The multi-threaded parse gives the same doubles as Python's float() for every layout
    LAMMPS writes (a trailing space or none; nan, -nan, inf), and a token that is no plain
    number (1_0, which float() would take) is a one-line ReadError, not an Arrow exception."""
    import numpy as np
    import pytest

    from stressgrid import ReadError
    from stressgrid.io._text import parse_block

    rng = np.random.default_rng(11)
    vals = rng.normal(size=(500, 7)) * 10.0 ** rng.integers(-300, 300, (500, 7))
    toks = [["%.17g" % v for v in row] for row in vals]
    toks[3][2], toks[7][0], toks[9][6] = "-nan", "inf", "nan"
    want = np.array([[float(t) for t in row] for row in toks])
    for end in (" \n", "\n"):
        text = "".join(" ".join(row) + end for row in toks).encode()
        got = parse_block(text, 7, "x.dump", 10)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(parse_block(text[:-1], 7, "x.dump", 10), want)
    with pytest.raises(ReadError, match=r"x.dump, line 10: a field is not a plain number"):
        parse_block(b"1 2 3\n4 1_0 6\n", 3, "x.dump", 10)
