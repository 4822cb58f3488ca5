"""Quadrature rules on a box: exactness of tensor Gauss, Sobol properties, box validation."""

from __future__ import annotations

import numpy as np
import pytest

from dlcc_pin.errors import ProblemDefinitionError, ShapeError
from dlcc_pin.quadrature import (
    MAX_GAUSS_NODES,
    MAX_SPARSE_NODES,
    box_from_domain,
    gauss_legendre_rule,
    gauss_nodes_for_degree,
    make_rule,
    smolyak_level_for_degree,
    smolyak_rule,
    smolyak_size_bound,
    sobol_rule,
)

LOW = np.array([-0.5, 0.2, -3.0])
HIGH = np.array([1.5, 0.9, 1.0])


def _exact_mean(powers: tuple[int, ...]) -> float:
    """Mean over the box of prod x_a^k_a, from the antiderivative."""
    out = 1.0
    for lo, hi, k in zip(LOW, HIGH, powers, strict=True):
        out *= (hi ** (k + 1) - lo ** (k + 1)) / ((k + 1) * (hi - lo))
    return out


@pytest.mark.parametrize("p", [1, 2, 3, 5])
def test_gauss_exact_up_to_per_variable_degree(p: int) -> None:
    rule = gauss_legendre_rule(LOW, HIGH, p)
    assert rule.size == p**3
    assert rule.weights.sum() == pytest.approx(1.0, abs=1e-14)
    assert rule.volume == pytest.approx(np.prod(HIGH - LOW))
    X = rule.nodes
    assert np.all((X > LOW) & (X < HIGH))
    top = 2 * p - 1
    for powers in [(top, 0, 0), (top, top, top), (1, top, 2 % (top + 1))]:
        got = rule.mean(np.prod(X ** np.array(powers), axis=1))
        assert got == pytest.approx(_exact_mean(powers), rel=1e-12, abs=1e-12)
    # one degree more in one variable is not exact any more
    powers = (2 * p, 0, 0)
    got = rule.mean(np.prod(X ** np.array(powers), axis=1))
    assert abs(got - _exact_mean(powers)) > 1e-8


@pytest.mark.parametrize("level", [0, 1, 2, 3])
def test_smolyak_exact_up_to_total_degree(level: int) -> None:
    rule = smolyak_rule(LOW, HIGH, level)
    assert rule.kind == "sparse" and rule.level == level
    assert rule.weights.sum() == pytest.approx(1.0, abs=1e-12)
    X = rule.nodes
    assert np.all((X > LOW) & (X < HIGH))
    top = 2 * level + 1
    for powers in [(top, 0, 0), (0, 0, top), (top - 1, 1, 0), (1, 1, top - 2 if top > 2 else 0)]:
        got = rule.mean(np.prod(X ** np.array(powers), axis=1))
        assert got == pytest.approx(_exact_mean(powers), rel=1e-11, abs=1e-11)
    powers = (top + 1, 0, 0)  # one degree more is not exact any more
    got = rule.mean(np.prod(X ** np.array(powers), axis=1))
    assert abs(got - _exact_mean(powers)) > 1e-8


def test_smolyak_node_counts_and_level_choice() -> None:
    # far fewer nodes than the tensor rule of the same exactness (4^14, 5^14)
    assert smolyak_rule(-np.ones(14), np.ones(14), 3).size == 4117
    assert smolyak_rule(-np.ones(4), np.ones(4), 3).size == 137
    assert [smolyak_level_for_degree(d) for d in (1, 2, 3, 6, 7, 8)] == [0, 1, 1, 3, 3, 4]


def test_gauss_nodes_for_degree() -> None:
    assert [gauss_nodes_for_degree(d) for d in (0, 1, 2, 3, 4, 5, 6)] == [1, 1, 2, 2, 3, 3, 4]


def test_sobol_rule_is_seeded_inside_and_accurate() -> None:
    a = sobol_rule(LOW, HIGH, 2**12, seed=3)
    b = sobol_rule(LOW, HIGH, 2**12, seed=3)
    c = sobol_rule(LOW, HIGH, 2**12, seed=4)
    assert a.kind == "sobol" and a.size == 4096
    np.testing.assert_array_equal(a.nodes, b.nodes)
    assert not np.array_equal(a.nodes, c.nodes)
    assert np.all((a.nodes >= LOW) & (a.nodes <= HIGH))
    assert a.weights.sum() == pytest.approx(1.0, abs=1e-12)
    # a smooth integrand: QMC error well below 1e-3 with 4096 points
    vals = np.prod(a.nodes ** np.array([2, 1, 2]), axis=1)
    assert a.mean(vals) == pytest.approx(_exact_mean((2, 1, 2)), rel=1e-3)


def test_sobol_needs_power_of_two() -> None:
    with pytest.raises(ProblemDefinitionError, match="power of two"):
        sobol_rule(LOW, HIGH, 1000)


def test_rules_are_read_only_copies() -> None:
    rule = gauss_legendre_rule(LOW, HIGH, 2)
    with pytest.raises(ValueError):
        rule.nodes[0, 0] = 1.0
    low = LOW.copy()
    rule = gauss_legendre_rule(low, HIGH, 2)
    low[0] = 100.0
    assert rule.low[0] == LOW[0]


def test_make_rule_auto_switches_to_smolyak_then_sobol() -> None:
    small = make_rule("auto", np.zeros(4) - 1, np.ones(4), degree=8)  # 5^4 = 625 nodes
    assert small.kind == "gauss" and small.nodes_per_dim == 5
    n = 8  # 5^8 = 390625 > MAX_GAUSS_NODES: the Smolyak grid exact for degree 9 (level 4)
    big = make_rule("auto", np.zeros(n) - 1, np.ones(n), degree=8)
    assert 5**n > MAX_GAUSS_NODES
    assert big.kind == "sparse" and big.level == 4 and big.size <= MAX_SPARSE_NODES
    # 18 states: level 4 is beyond the budget, level 3 is the finest within it
    wide = make_rule("auto", np.zeros(18) - 1, np.ones(18), degree=8)
    assert wide.kind == "sparse" and wide.level == 3
    assert smolyak_size_bound(18, 4) > MAX_SPARSE_NODES >= smolyak_size_bound(18, 3)
    # so many states that even level 2 is beyond it: Sobol
    huge = make_rule("auto", np.zeros(120) - 1, np.ones(120), degree=8)
    assert smolyak_size_bound(120, 2) > MAX_SPARSE_NODES
    assert huge.kind == "sobol" and huge.size == 2**13


def test_smolyak_size_bound_bounds_the_grid() -> None:
    for n, level in ((2, 3), (5, 2), (9, 3), (12, 3)):
        size = smolyak_rule(np.zeros(n) - 1, np.ones(n), level).size
        assert size <= smolyak_size_bound(n, level)
    with pytest.raises(ProblemDefinitionError, match="quadrature"):
        make_rule("simpson", np.zeros(2), np.ones(2), degree=2)  # type: ignore[arg-type]


def test_box_validation() -> None:
    low, high = box_from_domain([(-1, 2), (0, 3)], 2)
    np.testing.assert_array_equal(low, [-1, 0])
    np.testing.assert_array_equal(high, [2, 3])
    with pytest.raises(ShapeError, match=r"expected shape \(3, 2\), found \(2, 2\)"):
        box_from_domain([(-1, 2), (0, 3)], 3)
    with pytest.raises(ProblemDefinitionError, match="x2 needs low < high"):
        box_from_domain([(-1, 2), (3, 3)], 2)
    with pytest.raises(ProblemDefinitionError, match="finite"):
        box_from_domain([(-1, np.inf)], 1)


# --- the Sobol points' cache ------------------------------------------------------------------


@pytest.fixture
def sobol_folder(tmp_path, monkeypatch):
    from dlcc_pin import cache, quadrature

    monkeypatch.setenv(cache.ENV_DIR, str(tmp_path))
    monkeypatch.delenv(cache.ENV_OFF, raising=False)
    monkeypatch.setattr(quadrature, "_SOBOL", {})
    return tmp_path / "sobol"


def _scipy_sobol(low, high, n_points: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc

    U = qmc.Sobol(d=len(low), scramble=True, seed=seed).random_base2(int(np.log2(n_points)))
    return qmc.scale(U, low, high)


def test_sobol_nodes_are_scipys_from_scipy_disk_and_memory(sobol_folder) -> None:
    """The rule's nodes are qmc.scale(qmc.Sobol(...).random_base2(m)) bit for bit: computed,
    read back from the disk cache in a new process memory, and from the process's memo; another
    seed or size is another entry, a random (seed None) rule is never stored."""
    from dlcc_pin import quadrature

    ref = _scipy_sobol(LOW, HIGH, 2**9, 5)
    np.testing.assert_array_equal(sobol_rule(LOW, HIGH, 2**9, seed=5).nodes, ref)
    assert len(list(sobol_folder.glob("*.npz"))) == 1
    quadrature._SOBOL.clear()
    np.testing.assert_array_equal(sobol_rule(LOW, HIGH, 2**9, seed=5).nodes, ref)  # disk
    np.testing.assert_array_equal(sobol_rule(LOW, HIGH, 2**9, seed=5).nodes, ref)  # memory
    sobol_rule(LOW, HIGH, 2**9, seed=6)
    sobol_rule(LOW, HIGH, 2**8, seed=5)
    sobol_rule(LOW, HIGH, 2**8, seed=None)
    assert len(list(sobol_folder.glob("*.npz"))) == 3


def test_a_bad_sobol_entry_is_not_trusted(sobol_folder) -> None:
    """A corrupt file or points outside the unit cube under the right key: scipy's points."""
    from dlcc_pin import quadrature

    ref = _scipy_sobol(LOW, HIGH, 2**6, 2)
    sobol_rule(LOW, HIGH, 2**6, seed=2)
    (entry,) = sobol_folder.glob("*.npz")
    key = str(np.load(entry)["key"])
    for U in (None, np.full((2**6, 3), 1.5), np.zeros((2**5, 3))):
        if U is None:
            entry.write_bytes(b"not an npz")
        else:
            np.savez(entry, key=np.array(key), U=U)
        quadrature._SOBOL.clear()
        np.testing.assert_array_equal(sobol_rule(LOW, HIGH, 2**6, seed=2).nodes, ref)


def test_a_process_reading_cached_sobol_points_never_imports_scipy_stats(sobol_folder) -> None:
    """What a warm `dlcc check` of a 12-state GHJB design saves (~0.5 s)."""
    from tests.reference.fresh_process import fresh_process_lines

    nodes = sobol_rule(LOW, HIGH, 2**7, seed=0).nodes
    code = (
        "import sys, numpy as np\n"
        "from dlcc_pin.quadrature import sobol_rule\n"
        f"r = sobol_rule(np.array({LOW.tolist()!r}), np.array({HIGH.tolist()!r}), 128, 0)\n"
        "print(r.nodes.tobytes().hex())\n"
        "print('scipy.stats' in sys.modules)\n"
    )
    assert fresh_process_lines(code) == [nodes.tobytes().hex(), "False"]
