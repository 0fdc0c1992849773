"""A one-action semantics for tests: ``sweep`` moves the low hand from one side of
panda_blocks' table to the other (start it at :data:`START`).  The straight line
between the two passes through the table, so a planner that checks its motions
too coarsely returns a trajectory the fine re-check of the streamed interpolation
refuses."""

import numpy as np

from tmkit_planner.semantics import MoveTo, Semantics

#: (panda_joint1, panda_joint2, panda_joint4, panda_joint6) beside the table, the hand low
START = (-1.4, 0.7, -1.8, 2.0)
TARGET = (1.4, 0.7, -1.8, 2.0)
ARM = [0, 1, 3, 5]


def start_q(scene) -> np.ndarray:
    q = scene.start_q.copy()
    q[ARM] = START
    return q


class Sweep(Semantics):
    name = "sweep"

    def __init__(self, scene):
        self.start = start_q(scene)
        self.target = scene.start_q.copy()
        self.target[ARM] = TARGET

    def domain_text(self):
        return "(define (domain sweep) (:predicates (swept)) (:action sweep :parameters () :effect (swept)))"

    def objects(self, world):
        return {}

    def initial_state(self, world):
        return set()

    def refine(self, action, world):
        return [MoveTo(configuration=self.target, label="the other side")]


def make_semantics(scene):
    return Sweep(scene)
