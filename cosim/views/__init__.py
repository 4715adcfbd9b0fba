"""Views of one run, from its output folder or its simulation.

- :mod:`cosim.views.plot` — ``plot.png``: the road, the ego's path, speed and offset over time;
- :mod:`cosim.views.figures` — ``cosim figures``: the paper's figures of a run;
- :mod:`cosim.views.animate` — ``cosim animate``: a video of the run;
- :mod:`cosim.views.replay` — ``cosim replay``: the files sumo-gui needs, and opening it.
"""
