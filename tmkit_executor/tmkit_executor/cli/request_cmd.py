"""``tmkit request``: call a running planner node's /tmkit/plan_task service.

It is also the example client: a short rclpy node that calls the service and
writes the returned plan file.
"""

from __future__ import annotations

import sys
import time

import click


def call_plan_task(goal: str = "", problem: str = "", scene: str = "", domain: str = "",
                   timeout: float = 0.0, seed: int = -1, wait: float = 10.0, service: str = "/tmkit/plan_task"):
    """Call the planner; returns the PlanTask response (raises TimeoutError if no planner answers).

    Text holding a NUL is refused with ValueError before anything is sent (ROS strings end at NUL).
    """
    from tmkit_planner.guard import nul_refusal

    refusal = nul_refusal({"goal": goal, "problem": problem, "scene": scene, "domain": domain})
    if refusal:
        raise ValueError(refusal)
    import rclpy
    from tmkit_msgs.srv import PlanTask

    own = not rclpy.ok()
    if own:
        rclpy.init()
    node = rclpy.create_node("tmkit_request")
    try:
        client = node.create_client(PlanTask, service)
        if not client.wait_for_service(timeout_sec=wait):
            raise TimeoutError(f"no planner serves {service} (waited {wait:g} s); start one with: tmkit node planner")
        req = PlanTask.Request(goal=goal, problem=problem, scene=scene, domain=domain, timeout=float(timeout), seed=int(seed))
        future = client.call_async(req)
        limit = time.monotonic() + (timeout if timeout > 0 else 600.0) + 30.0
        while not future.done():
            rclpy.spin_once(node, timeout_sec=0.1)
            if time.monotonic() > limit:
                raise TimeoutError("the planner did not answer in time")
        return future.result()
    finally:
        node.destroy_node()
        if own:
            rclpy.try_shutdown()


@click.command()
@click.option("--goal", default="", help="PDDL goal formula.")
@click.option("--problem", "problem_path", type=click.Path(exists=True, dir_okay=False), help="PDDL problem file.")
@click.option("--scene", default="", help="Scene name, path or YAML; empty = the planner's default.")
@click.option("--domain", default="", help="PDDL domain; empty = the planner's default.")
@click.option("--timeout", default=0.0, help="Planning time limit (s); 0 = the planner's default.")
@click.option("--seed", default=-1, help="Motion seed; negative = the planner's default.")
@click.option("--wait", default=10.0, show_default=True, help="Seconds to wait for the planner service.")
@click.option("-o", "--output", type=click.Path(dir_okay=False, allow_dash=True), help="Write the plan file here (default stdout).")
def request(goal, problem_path, scene, domain, timeout, seed, wait, output):
    """Ask a running planner node for a plan (calls /tmkit/plan_task)."""
    problem = open(problem_path, encoding="utf-8").read() if problem_path else ""
    try:
        res = call_plan_task(goal=goal, problem=problem, scene=scene, domain=domain, timeout=timeout, seed=seed, wait=wait)
    except (TimeoutError, ValueError) as e:
        click.echo(f"error: {e}", err=True)
        raise SystemExit(2) from None
    if not res.success:
        click.echo(f"error: {res.message}", err=True)
        raise SystemExit(1)
    click.echo(f"{res.message} (planning time {res.planning_time:.2f} s)", err=True)
    if output and output != "-":
        with open(output, "w", encoding="utf-8") as f:
            f.write(res.plan_file)
        click.echo(f"wrote {output}", err=True)
    else:
        sys.stdout.write(res.plan_file)
