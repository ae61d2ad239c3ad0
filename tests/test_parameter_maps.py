from importlib import resources

import numpy as np
import pytest

import jaxreasons
from jaxreasons._errors import InputError
from jaxreasons.weights._parameter_maps import parameter_grid, parameter_map
from jaxreasons.weights._regions import winner_regions

# Float64 references to 1e-12: the whole module runs with x64 on.
pytestmark = pytest.mark.x64

EXAMPLE = str(resources.files("jaxreasons") / "data" / "example.json")  # the installed copy


@pytest.fixture(scope="module")
def scenario():
    return jaxreasons.load_scenario(EXAMPLE)


def test_parameter_map_matches_pointwise_evaluation(scenario):
    d_th = [4.0, 10.0, 16.0]
    t_th = [2.0, 6.0]
    w = [0.2, 0.6, 0.2]
    pm = parameter_map(scenario, {"d_th": d_th, "t_th": t_th}, w)
    assert pm.names == ("d_th", "t_th") and pm.units == ("m", "s")
    k, n = len(scenario.candidate_names), len(scenario.agent_names)
    assert pm.agent_scores.shape == (3, 2, k, n) and pm.winner.shape == (3, 2)
    dtype = pm.agent_scores.dtype
    for i, a in enumerate(d_th):
        for j, b in enumerate(t_th):
            params = scenario.params.replace(d_th=np.asarray(a, dtype), t_th=np.asarray(b, dtype))
            ev = jaxreasons.evaluate(scenario, w, params=params)
            np.testing.assert_allclose(
                np.asarray(pm.agent_scores[i, j]), np.asarray(ev.agent_scores), rtol=1e-6, atol=1e-7
            )
            np.testing.assert_allclose(
                np.asarray(pm.scores[i, j]), np.asarray(ev.scores), rtol=1e-6, atol=1e-7
            )
            s = np.asarray(ev.scores, np.float64)
            top = np.sort(s)
            if top[-1] - top[-2] > 1e-5:
                assert int(pm.winner[i, j]) == int(np.argmax(s))
            areas = [r.area for r in winner_regions(np.asarray(pm.agent_scores[i, j]))]
            np.testing.assert_allclose(pm.areas[i, j], areas, atol=1e-9)
            np.testing.assert_allclose(pm.areas[i, j].sum(), 1.0, atol=1e-9)


def test_one_axis_and_default_weights(scenario):
    pm = parameter_map(scenario, {"k2": [0.05, 0.2, 0.8]}, regions=False)
    assert pm.areas is None and pm.winner.shape == (3,)
    np.testing.assert_allclose(np.asarray(pm.weights), np.asarray(scenario.weights))
    import matplotlib.pyplot as plt

    from jaxreasons.plot import parameter_map_figure

    fig = parameter_map_figure(pm._replace(areas=np.full((3, pm.scores.shape[1]), 0.25)))
    assert len(fig.axes) == 2 and fig.axes[1].get_ylabel() == "winner-region area"
    assert len(fig.axes[1].lines) == pm.scores.shape[1]
    plt.close(fig)


def test_parameter_grid_shapes(scenario):
    grid = parameter_grid(scenario.params, {"k1": [0.1, 0.2], "t_driver": [4.0, 8.0, 12.0]})
    assert grid.k1.shape == grid.d_th.shape == (2, 3)
    np.testing.assert_allclose(np.asarray(grid.t_driver[1]), [4.0, 8.0, 12.0])
    np.testing.assert_allclose(np.asarray(grid.d_th), float(scenario.params.d_th))


def test_bad_axes(scenario):
    with pytest.raises(InputError, match="axes.speed"):
        parameter_map(scenario, {"speed": [1.0]})
    with pytest.raises(InputError, match="^axes"):
        parameter_map(scenario, {"k1": [0.1], "k2": [0.1], "k3": [0.1]})
    with pytest.raises(InputError, match="axes.d_th"):
        parameter_map(scenario, {"d_th": [np.nan]})
    with pytest.raises(InputError, match="weights"):
        parameter_map(scenario, {"d_th": [5.0]}, [0.5, 0.5])
