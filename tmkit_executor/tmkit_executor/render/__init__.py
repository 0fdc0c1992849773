"""Pictures of task-motion plans: storyboards, animations and joint plots (ROS-free).

Three entry points, each taking a :class:`~tmkit_planner.scene.SceneModel` and a
parsed :class:`~tmkit_planner.planfile.Plan`:

- :func:`render_storyboard` draws the scene at the start and after every action
  (motions and reparents applied in order, as the checker does) in a grid of
  panels, one caption per action, the objects the action moved outlined and
  labelled, the hand's path of that action traced.  PNG, SVG or PDF.
- :func:`render_animation` plays the timed execution (the executor's own
  schedule, :func:`tmkit_executor.stream.build_schedule`: the same states it
  streams) into an animated GIF written with Pillow.
- :func:`plot_joints` plots joint positions and velocities over time with the
  action boundaries marked.

Everything is drawn with matplotlib's Agg canvas directly (no pyplot, no
display).  The robot is drawn from its Pinocchio geometry model: the collision
meshes by default (few triangles, quick) or the visual meshes (decimated by
vertex clustering), flat-shaded in a neutral gray with back faces culled;
environment objects are drawn as their shapes in the scene's colors; a ground
plane larger than the scene (the floor) becomes a light plane clipped to the
view.  All panels and frames share one camera, chosen from the robot base and
the objects (``azim``/``elev`` override it).

Errors a user can act on (variables not in the robot, bad reparents, a plan
without motions for an animation, an unknown output format) raise
:class:`RenderError`.
"""

from __future__ import annotations

from .animation import AnimationInfo, animation_times, render_animation
from .base import ANIMATION_FORMATS, MESH_SOURCES, PLOT_FORMATS, STORYBOARD_FORMATS, RenderError
from .camera import View, auto_view
from .meshes import SceneDrawing
from .plots import PlotInfo, plot_joints
from .steps import Step, plan_steps
from .storyboard import PanelLayout, StoryboardLayout, render_storyboard
from .timeline import StepTimeline, plan_timeline

__all__ = [
    "ANIMATION_FORMATS",
    "MESH_SOURCES",
    "PLOT_FORMATS",
    "STORYBOARD_FORMATS",
    "AnimationInfo",
    "PanelLayout",
    "PlotInfo",
    "RenderError",
    "SceneDrawing",
    "Step",
    "StepTimeline",
    "StoryboardLayout",
    "View",
    "animation_times",
    "auto_view",
    "plan_steps",
    "plan_timeline",
    "plot_joints",
    "render_animation",
    "render_storyboard",
]
