#!/usr/bin/env python3
"""A minimal pathvel client in Python (eclipse-zenoh), speaking the wire contract.

It sends the wall task as a query on `pathvel/{robot}/task` (its `model.urdf` reduced to the file
name: the service finds models by name) and keeps the owned session's secret from the reply, then
runs a lock-step loop at 1 kHz of simulated time: publish the state on `pathvel/{robot}/state`
with its tag — hex HMAC-SHA256 of the payload under the secret — as the attachment, wait for the
command with the same `seq` on `pathvel/{robot}/command` and a valid tag (anything else is
dropped as forged), integrate σ with the commanded σ̈, and at the end release the session on
`pathvel/{robot}/release` (so the robot id is free for the next client). The "robot" is ideal
(it is exactly on the reference: closed-form inverse kinematics of the planar two-link arm of
`models/two_link_planar.urdf` along the task's line, no contact force) — enough to show the
protocol; `pathvel sim-client` is the real simulator client.

    cargo run --release -- serve &          # the service, embedded peer on tcp/127.0.0.1:7447
    pip install eclipse-zenoh
    python3 examples/python_client.py       # [--connect tcp/HOST:PORT] [--robot ID]
"""

import argparse
import hashlib
import hmac
import json
import math
import queue
import re
import time

import zenoh

L1 = L2 = 1.0  # two_link_planar.urdf
START, LENGTH = (1.2, -0.4), 0.8  # models/tasks/wall_2link.toml: x = 1.2, y from -0.4 to 0.4


def ik(x, y):
    """Elbow branch q2 < 0 (the task's q_init)."""
    c2 = (x * x + y * y - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    q2 = -math.acos(max(-1.0, min(1.0, c2)))
    q1 = math.atan2(y, x) - math.atan2(L2 * math.sin(q2), L1 + L2 * math.cos(q2))
    return q1, q2


def joint_speeds(q, xd, yd):
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    j = [[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]]
    det = j[0][0] * j[1][1] - j[0][1] * j[1][0]
    return ((j[1][1] * xd - j[0][1] * yd) / det, (-j[1][0] * xd + j[0][0] * yd) / det)


def tag(secret, payload):
    """The attachment of a message for an owned session."""
    return hmac.new(secret.encode(), payload, hashlib.sha256).hexdigest()


def authentic(secret, sample):
    att = sample.attachment
    return att is not None and hmac.compare_digest(att.to_bytes().decode(errors="replace"),
                                                   tag(secret, sample.payload.to_bytes()))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447")
    ap.add_argument("--robot", default="py")
    ap.add_argument("--task", default="models/tasks/wall_2link.toml")
    args = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    base = f"pathvel/{args.robot}"
    inbox = queue.Queue()
    secret = session_id = None
    # The service finds the model by its file name in its model directory.
    task = re.sub(r'urdf\s*=\s*"(?:[^"]*/)?([^"/]+)"', r'urdf = "\1"', open(args.task).read(), count=1)
    with zenoh.open(conf) as session:
        def receive(kind):
            def on(sample):
                if secret is not None and authentic(secret, sample):
                    inbox.put((kind, json.loads(sample.payload.to_string())))
            return on
        session.declare_subscriber(f"{base}/command", receive("command"))
        session.declare_subscriber(f"{base}/error", receive("error"))
        deadline = time.time() + 20
        while secret is None:
            for reply in session.get(f"{base}/task", payload=task, timeout=20.0):
                if reply.ok is not None:
                    answer = json.loads(reply.ok.payload.to_string())
                    secret, session_id = answer["secret"], answer["session"]
                else:
                    raise SystemExit(f"the service refused the task: {reply.err.payload.to_string()}")
            if secret is None:
                if time.time() > deadline:
                    raise SystemExit(f"no pathvel service answers on {args.connect} (is `pathvel serve` running?)")
                time.sleep(0.05)

        sigma, sigma_dot, dt, seq = 0.0, 0.0, 1e-3, 0
        applied = None  # the sigma_ddot this side applied in the last cycle (reported back)
        t0 = time.perf_counter()
        statuses = {}
        while True:
            seq += 1
            q = ik(START[0], START[1] + sigma)
            qd = joint_speeds(q, 0.0, sigma_dot)
            state = {"seq": seq, "t": seq * dt, "sigma": sigma, "sigma_dot": sigma_dot,
                     "q": list(q), "q_dot": list(qd), "force": [0.0, 0.0], "session": session_id}
            if applied is not None:
                state["sigma_ddot_applied"] = applied
            payload = json.dumps(state).encode()
            session.put(f"{base}/state", payload, attachment=tag(secret, payload))
            while True:
                kind, msg = inbox.get(timeout=5)
                if kind == "error":
                    print("service error:", msg)
                    continue
                if msg["seq"] == seq and msg.get("session") == session_id:
                    break
            statuses[msg["status"]] = statuses.get(msg["status"], 0) + 1
            a = applied = msg["sigma_ddot"]
            v1 = max(0.0, sigma_dot + a * dt)
            sigma, sigma_dot = sigma + 0.5 * (sigma_dot + v1) * dt, v1
            if sigma >= LENGTH - 1e-4 or (msg["status"] == "finished"):
                sigma = min(sigma, LENGTH)
                break
            if seq * dt > 10:
                break
        wall = time.perf_counter() - t0
        # Release the session: the robot id is free for the next client at once (else the service
        # keeps it owned until its --session-timeout without states).
        release = json.dumps({"session": session_id}).encode()
        for reply in session.get(f"{base}/release", payload=release, attachment=tag(secret, release), timeout=2.0):
            if reply.ok is None:
                print("the service refused the release:", reply.err.payload.to_string())
            elif not authentic(secret, reply.ok):
                print("a release answer without the session's tag: ignored")
            else:
                # Exactly {"robot", "session"} (a replayed session announcement names both too).
                answer = json.loads(reply.ok.payload.to_string())
                if set(answer) == {"robot", "session"} and answer["session"] == session_id:
                    print("released session", session_id)
        print(f"reached sigma = {sigma:.4f} m of {LENGTH} m after {seq * dt:.3f} s simulated, {seq} commands,"
              f" {wall / seq * 1e6:.0f} us per round trip; statuses {statuses}")


if __name__ == "__main__":
    main()
