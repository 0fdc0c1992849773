# coarse.py: the blocks world on a coarser grid
from tmkit_planner.semantics.blocks import BlocksSemantics


def make_semantics(scene):
    return BlocksSemantics(scene, cell=0.2)
