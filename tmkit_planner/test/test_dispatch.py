"""The dispatcher's bookkeeping without ROS: choosing a planner, planners leaving, bounds, errors."""

import pytest

from tmkit_planner.dispatch import Dispatch, call_bound, no_planner_message, parse_planners, planner_stopped


def test_planners_parameter_is_read_as_absolute_namespaces_in_order():
    assert parse_planners("/p1,/p2,/p3") == ["/p1", "/p2", "/p3"]
    assert parse_planners(" p1 , /site_a/p2/ ") == ["/p1", "/site_a/p2"]


@pytest.mark.parametrize(
    "text,fragment",
    [
        ("", "no planner namespace given"),
        ("/p1,,/p2", "empty entry"),
        ("/p1,/2p", "'/2p' is not a ROS namespace"),
        ("/p-1", "is not a ROS namespace"),
        ("/", "is not a ROS namespace"),
        ("/p1,p1", "/p1 is given twice"),
    ],
)
def test_bad_planners_parameter_is_named(text, fragment):
    with pytest.raises(ValueError, match="parameter planners") as e:
        parse_planners(text)
    assert fragment in str(e.value)


def test_the_dispatchers_own_namespace_is_refused():
    with pytest.raises(ValueError, match="own namespace"):
        parse_planners("/p1,/d", own_namespace="/d")
    with pytest.raises(ValueError, match="own namespace"):
        parse_planners("/p1,/x", own_namespace="x/")
    assert parse_planners("/p1", own_namespace="/") == ["/p1"]


def _serving(names):
    d = Dispatch(names)
    for n in names:
        assert d.set_serving(n, True) == []
    return d


def test_requests_go_to_the_planner_with_the_fewest_outstanding():
    d = _serving(["/p1", "/p2", "/p3"])
    reqs = [d.new_request() for _ in range(6)]
    assert [d.choose(r) for r in reqs] == ["/p1", "/p2", "/p3", "/p1", "/p2", "/p3"]
    assert d.outstanding() == {"/p1": 2, "/p2": 2, "/p3": 2}
    # /p2 answers both of its requests: the next two go there
    assert d.release(reqs[1], answered=True) == "/p2"
    assert d.release(reqs[4], answered=True) == "/p2"
    a, b, c = (d.new_request() for _ in range(3))
    assert d.choose(a) == "/p2" and d.choose(b) == "/p2"
    # all equal again (2 each): the tie goes to the one sent the fewest so far (/p1, /p3: 2; /p2: 4)
    assert d.choose(c) == "/p1"
    assert d.counts()["/p2"] == {"sent": 4, "answered": 2, "outstanding": 2}


def test_one_client_after_another_still_spreads_over_the_planners():
    d = _serving(["/p1", "/p2", "/p3"])
    got = []
    for _ in range(6):
        r = d.new_request()
        got.append(d.choose(r))
        d.release(r, answered=True)
    assert got == ["/p1", "/p2", "/p3", "/p1", "/p2", "/p3"]


def test_a_planner_that_leaves_gives_back_its_outstanding_requests():
    d = _serving(["/p1", "/p2"])
    r1, r2, r3 = (d.new_request() for _ in range(3))
    assert [d.choose(r) for r in (r1, r2, r3)] == ["/p1", "/p2", "/p1"]
    assert d.set_serving("/p1", False) == [r1, r3]
    assert d.serving() == ["/p2"] and d.where(r1) is None and d.where(r2) == "/p2"
    # the orphans go to the planner that is left; releasing a request of a gone planner is a no-op
    assert d.release(r1, answered=True) is None
    assert d.choose(r1) == "/p2" and d.choose(r3) == "/p2"
    assert d.outstanding() == {"/p1": 0, "/p2": 3}
    # nobody left
    assert d.set_serving("/p2", False) == [r1, r2, r3]
    assert d.choose(d.new_request()) is None
    # it comes back
    d.set_serving("/p1", True)
    assert d.choose(r2) == "/p1"


def test_excluded_planners_and_planners_not_yet_serving_are_not_chosen():
    d = Dispatch(["/p1", "/p2", "/p3"])
    r = d.new_request()
    assert d.choose(r) is None  # none serves yet
    d.set_serving("/p3", True)
    d.set_serving("/p1", True)
    assert d.choose(r, exclude={"/p1"}) == "/p3"
    with pytest.raises(ValueError, match="already outstanding"):
        d.choose(r)
    d.release(r, answered=False)
    assert d.choose(r, exclude={"/p1", "/p3"}) is None


def test_a_forwarded_call_is_bounded_by_the_requests_own_timeout():
    assert call_bound(5.0, 60.0, 30.0) == 35.0
    assert call_bound(0.0, 60.0, 30.0) == 90.0  # 0: the planners' default
    assert call_bound(-1.0, 60.0, 0.0) == 60.0


def test_answers_of_a_planner_that_stopped_are_told_from_real_answers():
    assert planner_stopped(success=False, message="planning was canceled")
    assert planner_stopped(success=False, message="the planner is shutting down")
    assert planner_stopped(success=False, message="x", status="canceled")
    # the client's own cancel is a real answer
    assert not planner_stopped(success=False, message="planning was canceled", status="canceled", cancel_requested=True)
    assert not planner_stopped(success=False, message="unknown object 'block_q'", status="invalid_request")
    assert not planner_stopped(success=True, message="found a plan with 6 actions", status="success")


def test_the_no_planner_error_names_the_planners_and_the_failures():
    msg = no_planner_message(["/p1", "/p2"], "tmkit/plan_task", 10.0, {"/p1": "rejected the goal"})
    assert "none of /p1, /p2 serves tmkit/plan_task" in msg
    assert "waited 10 s" in msg and "/p1: rejected the goal" in msg
