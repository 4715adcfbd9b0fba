"""What the planner's predictions start from: short histories, a settled start, predicted
headings, the margin's learning and its recovery rule measured on the vehicles' motion."""

import numpy as np
import pytest

from nnmpc import evaluation
from nnmpc.evaluation import Prediction
from nnmpc.nnmpc import NNMPCParams, NNMPCPlanner
from nnmpc.prediction import ConstantVelocityPredictor, Predictor, history_step, resample_history
from tests.helpers import planner_input, track


def test_a_short_history_is_extended_back_at_the_vehicles_velocity():
    # two samples 0.05 s apart of a car at 3 m/s; resampled every 0.3 s into 8 samples
    h = np.array([[10.0, 2.0], [10.15, 2.0]])
    out = resample_history(h, 6, 8, history_step(3.0, 0.0, 0.3))
    np.testing.assert_allclose(out[-1], [10.15, 2.0])
    np.testing.assert_allclose(np.diff(out, axis=0), np.tile([0.9, 0.0], (7, 1)))
    stood = resample_history(h, 6, 8)  # no velocity given: it is taken to have stood
    np.testing.assert_array_equal(stood, np.tile([10.15, 2.0], (8, 1)))
    full = np.cumsum(np.full((60, 2), 0.1), axis=0)  # long enough: nothing is made up
    np.testing.assert_array_equal(resample_history(full, 6, 8, np.array([5.0, 5.0])),
                                  full[::-1][::6][:8][::-1])  # fmt: skip
    assert not history_step(float("nan"), 0.0, 0.3).any()


class ZigzagPredictor(Predictor):
    """Constant velocity, but every other step 0.17 m to the left and back: how the
    Social-GAN's two-step calls forecast a standing car."""

    name = "zigzag"

    def __init__(self) -> None:
        super().__init__(dt=0.3)
        self.calls = 0

    def predict_next(self, agents, ego, road_heading=None):
        self.calls += 1
        nxt = ConstantVelocityPredictor(dt=0.3).predict_next(agents, ego)
        nxt[..., 1] += 0.17 if self.calls % 2 else -0.17
        return nxt


def test_a_standing_car_whose_forecast_zigzags_keeps_its_heading_and_a_moving_one_turns():
    p = NNMPCParams()
    ego = track("ego", 150.0, 0.0, 0.0)
    states = np.tile([150.0, 0.0, 0.0, 0.0], (1, p.steps + 1, 1))
    standing = track("broken", 180.0, 0.0, 0.0)
    turning = track("car", 160.0, 3.2, 3.0, psi=-0.2)  # its history heads 0.2 rad to the right
    pred = evaluation.predict(ZigzagPredictor(), ego, states, [standing, turning], 6, 0.0, p)
    np.testing.assert_array_equal(pred.psi[0, :, 0], 0.0)  # 0.17 m steps back and forth
    assert (pred.psi[0, :, 1] < 0).all() and pred.moving[0, :, 1].all()


class OptimisticPredictor(ConstantVelocityPredictor):
    """Constant velocity plus ``bias`` [m/s] along each vehicle's motion: a learnt model a
    little too sure that the leader drives away."""

    name = "optimistic"

    def __init__(self, bias: float) -> None:
        super().__init__(dt=0.3)
        self.bias = bias

    def predict_next(self, agents, ego, road_heading=None):
        nxt = super().predict_next(agents, ego)
        step = nxt - agents[:, :, -1]
        norm = np.maximum(np.linalg.norm(step, axis=-1, keepdims=True), 1e-9)
        return nxt + self.bias * self.dt * step / norm


def test_inside_the_margin_no_candidate_closes_in_on_the_leaders_measured_motion(monkeypatch):
    # 0.9 m behind a leader at 2.6 m/s (inside the 1 m buffer), the ego at 2.7 m/s; the
    # predictor sees the leader 0.3 m/s faster than it drives, so holding the speed looks
    # like falling back: plan after plan, 0.05 m at a time, the ego would creep into it.
    leader = track("lead", 154.9, 0.0, 2.6)
    ego = track("ego", 150.0, 0.0, 2.7)
    inp = planner_input(ego, [leader, track("broken", 182.0, 0.0, 0.0)])
    planner = NNMPCPlanner(predictor=OptimisticPredictor(0.3))
    cands = planner.candidates(inp)
    agents = planner._agents(inp)

    def verdict():
        ev = planner.evaluate(inp, cands, agents)
        return dict(zip([c.name for c in cands], ev.reason, strict=True))

    reasons = verdict()
    for name in ("source", "accelerate", "nudge-0.5m"):  # they keep or gain speed
        assert reasons[name].startswith("collision:lead"), (name, reasons[name])
    assert reasons["decelerate"] == ""  # falls back, as measured too
    monkeypatch.setattr(evaluation, "_closing_as_measured", lambda *a: False)
    assert verdict()["source"] == ""  # on the predictor's word alone it would creep on


def test_the_margin_learns_only_from_tracks_that_fill_the_predictors_window():
    planner = NNMPCPlanner()
    ego = track("ego", 150.0, 0.0, 3.0)
    old = track("old", 160.0, 3.2, 3.0)
    young = track("young", 140.0, 3.2, 3.0, n_hist=5)  # 0.2 s of track: its filter settles
    for k in range(3):
        move = np.array([0.9 * k, 0.0])
        shifted = [
            track(a.agent_id, *(a.xy + move), 3.0, n_hist=len(a.history) + 6 * k)
            for a in (old, young)
        ]
        planner.plan(planner_input(track("ego", *(ego.xy + move), 3.0), shifted, t=0.3 * k))
    assert "old" in planner.margin.errors and "young" not in planner.margin.errors


@pytest.mark.parametrize("settled", [True, False])
def test_a_settled_start_sees_the_traffic_drive_from_the_first_plan(settled):
    from cosim.simulation import Simulation
    from tests.helpers import OffsetPlanner, config

    cfg = config("agg-dense", seed=4, sensors={"settled_start": settled})
    with Simulation(cfg, OffsetPlanner(offset=0.0, speed=3.0)) as sim:
        st = sim.state
        agents = {a.agent_id: a for a in sim.perception.agents(sim.t)}
        moving = [vid for vid in agents if st.v[st.index(vid)] > 2.0]
        assert len(moving) >= 5
        err = [abs(agents[v].v - st.v[st.index(v)]) for v in moving]
        lengths = {len(agents[v].history) for v in moving}
        ego_hist = len(sim.perception.ego_history)
    if settled:  # velocities measured over the last 3 s, histories as long as later ones
        assert max(err) < 0.5 and lengths == {cfg.sensors.history} == {ego_hist}
    else:  # a filter that has just begun holds every vehicle at rest
        assert min(err) > 2.0 and lengths == {1} == {ego_hist}


def test_prediction_carries_the_estimated_velocities():
    p = NNMPCParams()
    ego = track("ego", 150.0, 0.0, 0.0)
    states = np.tile([150.0, 0.0, 0.0, 0.0], (1, p.steps + 1, 1))
    pred: Prediction = evaluation.predict(
        ConstantVelocityPredictor(dt=0.3), ego, states, [track("a", 160.0, 3.2, 2.0, psi=0.1)],
        6, 0.0, p,
    )  # fmt: skip
    np.testing.assert_allclose(pred.v0[0], 2.0 * np.array([np.cos(0.1), np.sin(0.1)]))


def test_a_box_already_off_the_road_may_come_back_or_stay_but_not_go_farther():
    from nnmpc.evaluation import road_checks
    from nnmpc.geometry import boxes_off_road
    from nnmpc.vehicle import BicycleParams
    from tests.helpers import straight_road

    road, veh, p = straight_road(), BicycleParams(), NNMPCParams()
    # centre 1 m to the right of the source lane's centre: its right corners 0.2 m past the
    # 1.6 m + 0.1 m edge (the ego cut a ramp's gore, say)
    off0 = boxes_off_road(road.lanes, road.lane_width, 150.0, -1.0, 0.0, 4.0, 1.8, 0.1)[0]
    assert off0 == pytest.approx(0.2)
    ys = {"back": [-1.0, -0.6, 0.0], "stay": [-1.0, -1.0, -1.0], "out": [-1.0, -1.2, -1.4]}
    states = np.array(
        [[[150.0 + 2 * k, y, 0.0, 3.0] for k, y in enumerate(v)] for v in ys.values()]
    )
    ok = road_checks(states, road, veh, p)
    assert ok[0].all() and ok[1].all() and not ok[2].any()
    on_road = states.copy()
    on_road[:, 0, 1] = 0.0  # starting on the road, no overhang is allowed at all
    assert not road_checks(on_road, road, veh, p)[1:].any()
