"""Rendered executions: one frame per world state, stepped by the world's rules."""

import pytest
import torch

from ltl_torchrl.envs import Map
from ltl_torchrl.envs.render import render_execution, render_rgb

MAP = Map(agent=(0, 0), facing="down", objects={"apple": (2, 0), "tree": (5, 5)})


def frame(m: Map) -> torch.Tensor:
    return torch.from_numpy(render_rgb(m, cell=24)).permute(2, 0, 1)


def test_one_frame_per_state_each_the_world_after_that_action():
    frames = render_execution(MAP, ["down", "use", "up", "up"])  # the last "up" hits the edge
    assert frames.dtype == torch.uint8 and frames.shape == (5, 3, 180, 168)
    assert torch.equal(frames[0], frame(MAP))
    assert torch.equal(frames[1], frame(Map(agent=(1, 0), facing="down", objects=MAP.objects)))
    picked = frames[2]  # the apple left the grid for the inventory strip
    assert not torch.equal(picked, frames[1])
    assert torch.equal(picked[:, :168], frame(Map(agent=(1, 0), facing="down",
                                                  objects={"tree": (5, 5)}))[:, :168])
    assert not torch.equal(frames[3], frames[2])  # moved up
    assert torch.equal(frames[4], frames[3])  # blocked by the edge: nothing changes


def test_caption_band_on_every_frame_with_the_step():
    plain = render_execution(MAP, [0, 0])
    captioned = render_execution(MAP, [0, 0], caption="F apple - success")
    assert captioned.shape[:2] == plain.shape[:2] and captioned.shape[2] > plain.shape[2]
    band = captioned.shape[2] - plain.shape[2]
    assert torch.equal(captioned[:, :, band:], plain)
    assert not torch.equal(captioned[1, :, :band], captioned[2, :, :band])  # "step 1/2", "2/2"


def test_bad_input_fails_clearly():
    with pytest.raises(ValueError, match="unknown action 'jump'"):
        render_execution(MAP, ["down", "jump"])
    with pytest.raises(ValueError, match="unknown action 7"):
        render_execution(MAP, [7])
    with pytest.raises(TypeError, match="from a Map"):
        render_execution(MAP.to_json(), ["down"])
