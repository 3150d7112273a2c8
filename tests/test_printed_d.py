"""The robot fitted to the D(q) printed in thesis Sect. 3.11 (docs/robots.md, bench/printed_d.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from archsim.dynamics.robot import build_model, load_robot
from archsim.experiments.claims import printed_d

#: Thesis Sect. 3.11: the configuration (deg) and the D printed there, with each entry's printed digits
#: (workloads/experiments/thesis.toml).
Q_DEG, PRINTED = printed_d()


def _mass_matrix(spec, q):
    model = build_model(spec)
    m = pin.crba(model, model.createData(), np.asarray(q, dtype=float))
    return np.triu(m) + np.triu(m, 1).T


def _bench():
    path = Path(__file__).resolve().parents[1] / "bench" / "printed_d.py"
    spec = importlib.util.spec_from_file_location("printed_d", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_its_d_at_the_printed_configuration_is_the_printed_matrix_to_its_digits():
    d = _mass_matrix(load_robot("puma600-printed-d"), np.deg2rad(Q_DEG))
    for i, row in enumerate(PRINTED):
        for j, text in enumerate(row):
            # half a unit of the last printed digit; a printed 0 to 5e-5 (the finest digits printed)
            tol = 0.5 * 10.0 ** -len(text.split(".")[1]) if "." in text else 0.5e-4
            assert abs(d[i, j] - float(text)) <= tol, (i + 1, j + 1, d[i, j], text)


def test_every_link_is_physically_consistent():
    spec = load_robot("puma600-printed-d")
    for i in range(spec.n):
        m, inertia = spec.mass_kg[i], spec.inertia_kg_m2[i]
        moments = np.linalg.eigvalsh(inertia)
        assert m > 0 and moments[0] > 0
        assert moments[2] <= moments[0] + moments[1]  # triangle inequality
        s = spec.com_m[i]
        about = inertia + m * (s @ s * np.eye(3) - np.outer(s, s))
        pseudo = np.zeros((4, 4))  # [[Sigma, h], [h^T, m]]: positive definite = a realisable mass distribution
        pseudo[:3, :3] = 0.5 * np.trace(about) * np.eye(3) - about
        pseudo[:3, 3] = pseudo[3, :3] = m * s
        pseudo[3, 3] = m
        assert np.linalg.eigvalsh(pseudo)[0] > 0


def test_geometry_and_limits_are_appendix_ii():
    fit, app = load_robot("puma600-printed-d"), load_robot("puma600")
    for field in ("alpha_rad", "a_m", "d_m"):
        np.testing.assert_allclose(getattr(fit.dh, field), getattr(app.dh, field), atol=1e-12)
    np.testing.assert_allclose(fit.q_min_rad, app.q_min_rad, atol=1e-12)
    np.testing.assert_allclose(fit.q_max_rad, app.q_max_rad, atol=1e-12)


def test_no_q_gives_the_printed_d_from_appendix_ii_masses():
    """Axes 2 and 3 are parallel, a_2 apart: D22 - 2 D23 + D33 = link 2's own part + (m3 + ... + m6) a_2^2
    at every q (joint 3's sign reversed: D22 + 2 D23 + D33).  The printed matrix gives 24.3 (39.0)."""
    spec = load_robot("puma600")
    distal = spec.mass_kg[2:].sum() * spec.dh.a_m[1] ** 2
    rng = np.random.default_rng(3)
    for q in rng.uniform(spec.q_min_rad, spec.q_max_rad, (20, spec.n)):
        d = _mass_matrix(spec, q)
        assert d[1, 1] - 2 * d[1, 2] + d[2, 2] >= distal - 1e-9
    p = np.array([[float(x) for x in row] for row in PRINTED])
    assert max(p[1, 1] - 2 * p[1, 2] + p[2, 2], p[1, 1] + 2 * p[1, 2] + p[2, 2]) < distal


def test_the_derivation_regressor_is_pinocchios_mass_matrix():
    bench = _bench()
    spec = load_robot("puma600")
    rng = np.random.default_rng(5)
    for q in rng.uniform(spec.q_min_rad, spec.q_max_rad, (3, spec.n)):
        jac = bench.jacobians(spec, q)
        upper = np.triu_indices(spec.n)
        np.testing.assert_allclose(bench.regressor(jac) @ bench.parameters(spec), _mass_matrix(spec, q)[upper],
                                   rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize("text", ["inertia_products_kg_m2 = [0.0, 0.0]", "inertia_products_kg_m2 = [0.0, 'x', 0.0]"])
def test_a_bad_products_entry_is_one_error_naming_it(tmp_path, text):
    from archsim.errors import ConfigError

    src = (Path(__file__).resolve().parents[1] / "workloads" / "robots" / "puma560.toml").read_text()
    path = tmp_path / "arm.toml"
    path.write_text(src.replace("inertia_kg_m2 = [0.0071, 0.0267, 0.0267]", "inertia_kg_m2 = [0.0071, 0.0267, 0.0267]\n" + text, 1))
    with pytest.raises(ConfigError, match="link\\[0\\].inertia_products_kg_m2"):
        load_robot(str(path))
