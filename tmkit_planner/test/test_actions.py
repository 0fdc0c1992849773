"""tmkit_ros.actions: a goal's answer is not lost when it arrives before its request's future
is registered (rclpy 7.1 loses it: ros2/rclpy#1123).  An action server and a client in one
process over real DDS; the client's handle is slowed down right after it sends a request, so
the spinning thread takes the answer in between, every time."""

from __future__ import annotations

import threading
import time

import pytest
import rclpy
from rclpy.action import ActionClient as RclpyActionClient
from rclpy.action import ActionServer, GoalResponse
from rclpy.executors import MultiThreadedExecutor

from tmkit_msgs.action import ExecutePlan
from tmkit_ros.actions import ActionClient

pytestmark = pytest.mark.system

ACTION = "tmkit_test_actions/execute_plan"


class _SlowAfterSend:
    """A client handle that, after sending a request, waits for ``until`` (the race's window,
    held open until the spinning thread has taken the answer); ``taken`` is set when it has."""

    def __init__(self, handle, until: threading.Event, taken: threading.Event):
        self._handle, self._until, self._taken = handle, until, taken

    def __getattr__(self, name):
        attr = getattr(self._handle, name)
        if name.startswith("send_"):

            def send(*args):
                seq = attr(*args)
                assert self._until.wait(10.0), "the answer was not taken"
                return seq

            return send
        if name == "take_goal_response":

            def take(*args):
                got = attr(*args)
                if got is not None and got[0] is not None:
                    self._taken.set()
                return got

            return take
        return attr


class _Probe(RclpyActionClient):
    """rclpy's client, telling when it has handled a taken answer."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.handled = threading.Event()

    async def execute(self, taken_data):
        out = await super().execute(taken_data)
        if "goal" in taken_data:
            self.handled.set()
        return out


@pytest.fixture()
def ros():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    server_node = rclpy.create_node("tmkit_test_action_server", context=ctx)
    client_node = rclpy.create_node("tmkit_test_action_client", context=ctx)

    def on_goal(_goal):
        return GoalResponse.REJECT  # answered at once: the client's future must still see it

    server = ActionServer(server_node, ExecutePlan, ACTION, lambda h: ExecutePlan.Result(), goal_callback=on_goal)
    ex = MultiThreadedExecutor(num_threads=2, context=ctx)
    ex.add_node(server_node)
    ex.add_node(client_node)
    thread = threading.Thread(target=ex.spin, daemon=True)
    thread.start()
    yield client_node
    ex.shutdown(timeout_sec=2.0)
    server.destroy()
    thread.join(timeout=2.0)
    rclpy.shutdown(context=ctx)


def _send(client, until: threading.Event, taken: threading.Event, wait: float = 5.0) -> bool:
    """Whether the goal's future completes when its answer is taken before it is registered."""
    assert client.wait_for_server(timeout_sec=20.0)
    client._client_handle = _SlowAfterSend(client._client_handle, until, taken)
    fut = client.send_goal_async(ExecutePlan.Goal(plan_file="a x\n"))
    assert taken.wait(10.0), "the answer was taken while the request was being sent"
    deadline = time.monotonic() + wait
    while not fut.done() and time.monotonic() < deadline:
        time.sleep(0.01)
    return fut.done() and not fut.result().accepted


def test_an_answer_taken_before_its_future_is_registered_still_completes_it(ros):
    taken = threading.Event()
    # the send step goes on once the answer is taken; handling it waits for the step to end
    assert _send(ActionClient(ros, ExecutePlan, ACTION), taken, taken)


def test_rclpys_own_client_loses_that_answer(ros):
    """The reason for the class: rclpy's client, with the same timing, drops the answer."""
    client = _Probe(ros, ExecutePlan, ACTION)
    taken = threading.Event()
    assert not _send(client, client.handled, taken, wait=0.5)  # handled already: done now or never
    assert client.handled.is_set()
