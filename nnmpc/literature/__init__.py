"""The paper's two baselines as their own sources describe them (paper §IV-D-2).

- :mod:`nnmpc.literature.game_tree`: a game tree over the ego's and one other driver's discrete
  actions, with a belief over that driver's type (after Isele 2019, arXiv 1909.12914);
- :mod:`nnmpc.literature.probabilistic`: a yielding classifier on the relative acceleration and
  a lowest-expected-cost choice among longitudinal strategies (after Wei, Dolan and Litkouhi,
  IV 2013, "Autonomous Vehicle Social Behavior for Highway Entrance Ramp Management").

Both share :mod:`nnmpc.literature.scene`: the one-dimensional lane picture they reason in, their
driver model (IDM), their collision check and their motion and waypoints.  Nothing of the NNMPC
(its spiral candidates, safety filter, adaptive margin, terminal set or hand-over) is used; the
ego's waypoints go to the same low-level trackers as every planner's, the car's drive-by-wire.
"""
