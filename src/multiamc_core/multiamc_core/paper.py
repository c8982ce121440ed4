"""The paper's published results (Tables 2 and 3), for side-by-side comparison."""
from __future__ import annotations

# theta: (Multi-AMC RMS, AMC RMS, APPC RMS, Multi-AMC convergence s, AMC convergence s)
_TABLE_2 = {  # ideal case
    0.05: (2.395, 6.567, 20.393, 7.5, 22.0),
    0.1: (1.852, 4.331, 15.488, 7.1, 16.5),
    0.2: (1.411, 3.120, 11.721, 7.2, 12.7),
    0.3: (0.989, 1.815, 6.816, 5.9, 11.3),
    0.5: (0.641, 1.045, 3.304, 3.7, 9.5),
    1.0: (0.458, 0.606, 1.164, 4.1, 4.9),
    2.0: (0.584, 0.584, 0.761, 0.0, 0.0),
}
_TABLE_3 = {  # noisy case (input noise + 1-sample delay)
    0.05: (1.881, 4.390, 15.215, 7.0, 22.9),
    0.1: (1.746, 3.927, 14.047, 7.0, 13.8),
    0.2: (1.669, 3.192, 11.939, 7.2, 12.8),
    0.3: (1.340, 2.083, 7.739, 5.1, 12.7),
    0.5: (0.744, 1.014, 3.890, 4.6, 10.3),
    1.0: (0.508, 0.619, 1.415, 4.2, 4.8),
    2.0: (0.586, 0.586, 0.803, 0.0, 0.0),
}
PAPER_THETAS = tuple(_TABLE_2)
_SCHEME_COLUMN = {"multi-amc": 0, "amc": 1, "appc": 2}


def paper_value(case: str, theta: float, scheme: str) -> tuple[float | None, float | None]:
    """(RMS, convergence time) the paper prints for this row, or (None, None)."""
    table = _TABLE_2 if case == "ideal" else _TABLE_3
    row = next((v for t, v in table.items() if abs(t - theta) < 1e-9), None)
    if row is None:
        return None, None
    col = _SCHEME_COLUMN[scheme]
    convergence = row[3 + col] if col < 2 else None
    return row[col], convergence
