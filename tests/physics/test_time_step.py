"""The protocol's rest state does not depend on the time step (why the experiment may use dt = 0.05 s)."""

import pytest

from springmesh import build, metrics
from springmesh.experiments import paper
from springmesh.simulation import Simulator


@pytest.mark.slow
def test_rest_state_is_the_same_at_dt_001_and_005():
    # Backward Euler's fixed point is the static equilibrium whatever dt is; what can differ is the
    # path (stick/slip friction under the cube), which moved D_mean by < 0.4% in every protocol case
    # tried at both steps (5x5..20x20, SJ and CJ). 1% leaves room for that path dependence.
    out = {}
    for dt in (0.01, 0.05):
        model = build(paper.paper_scene("SJ", 5, 10.0, 1.0, dt=dt))
        result = Simulator(model).run()
        assert result.settled
        out[dt] = metrics.d_mean(model, result.state)
    assert out[0.05] == pytest.approx(out[0.01], rel=0.01)
