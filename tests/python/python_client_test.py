#!/usr/bin/env python3
"""The Python package (client_sdk/python/posecast) against the real posecast-server process:
health, actors, skeleton, subscribe (poses of `posecast-agent simulate`), publish, takes
download, errors, and the live-latency example. Run by CTest (tests/python/CMakeLists.txt) with
PYTHONPATH at the package the build assembled and the binaries in the environment:
POSECAST_SERVER_BIN, POSECAST_AGENT_BIN, POSECAST_PYTHON_EXAMPLE.
"""
import math
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import numpy

import posecast

SERVER = os.environ["POSECAST_SERVER_BIN"]
AGENT = os.environ["POSECAST_AGENT_BIN"]
EXAMPLE = os.environ["POSECAST_PYTHON_EXAMPLE"]


def wait_for(predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError("timed out after %.0f s waiting for %s" % (timeout_s, what))


def standing_frame(t_capture_ns=0, dx=0.0):
    """Six plausible site readings of an actor standing at the origin, identity orientations."""
    identity = (1.0, 0.0, 0.0, 0.0)
    positions = [(dx, 1.70, 0.0), (dx, 1.30, 0.05), (dx + 0.25, 0.85, 0.05),
                 (dx - 0.25, 0.85, 0.05), (dx + 0.1, 0.08, 0.0), (dx - 0.1, 0.08, 0.0)]
    return posecast.SensorFrame([posecast.SiteReading(p, identity) for p in positions],
                                t_capture_ns)


class ServerTest(unittest.TestCase):
    """One posecast-server (with a takes folder) and one simulated agent for every test."""

    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.TemporaryDirectory(prefix="posecast_python_")
        cls.takes_dir = os.path.join(cls.dir.name, "takes")
        port_file = os.path.join(cls.dir.name, "port")
        cls.server_log = open(os.path.join(cls.dir.name, "server.log"), "w")
        cls.server = subprocess.Popen(
            [SERVER, "--listen", "127.0.0.1:0", "--metrics-listen", "off", "--port-file",
             port_file, "--workers", "2", "--takes-dir", cls.takes_dir],
            stdout=cls.server_log, stderr=subprocess.STDOUT)
        cls.port = None

        def port_written():
            if cls.server.poll() is not None:
                raise AssertionError("posecast-server exited: %s" % cls.log())
            if not os.path.exists(port_file):
                return False
            with open(port_file) as f:
                match = re.search(r"grpc_port=(\d+)", f.read())
            cls.port = int(match.group(1)) if match else None
            return cls.port is not None

        wait_for(port_written, 60, "posecast-server's port file")
        cls.address = "127.0.0.1:%d" % cls.port
        cls.client = posecast.Client(cls.address, timeout_s=10)
        wait_for(lambda: cls.client.health() == "SERVING", 60, "health SERVING")
        cls.agent_log = open(os.path.join(cls.dir.name, "agent.log"), "w")
        cls.agent = subprocess.Popen(
            [AGENT, "simulate", "--server", cls.address, "--actor", "sim", "--rate", "40",
             "--loop", "--duration", "120", "--stats-interval", "0"],
            stdout=cls.agent_log, stderr=subprocess.STDOUT)

        def sim_exists():
            return any(a.name == "sim" and a.frames_synthesized > 0 for a in cls.client.actors())

        wait_for(sim_exists, 60, "the simulated actor's first pose")

    @classmethod
    def tearDownClass(cls):
        cls.client.close()
        for process in (cls.agent, cls.server):
            process.terminate()
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        cls.server_log.close()
        cls.agent_log.close()
        cls.dir.cleanup()

    @classmethod
    def log(cls):
        with open(os.path.join(cls.dir.name, "server.log")) as f:
            return f.read()

    def test_health_actors_and_skeleton(self):
        self.assertEqual(self.client.health(), "SERVING")
        sim = self.client.actor("sim")
        self.assertEqual(sim.publishers, 1)
        self.assertGreater(sim.frames_received, 0)
        self.assertIn("sim", [a.name for a in self.client.actors()])
        skeleton = self.client.skeleton("sim")
        self.assertEqual(len(skeleton.dof_names), sim.num_dofs)
        self.assertEqual(skeleton.dof_names[:3], ("root.tx", "root.ty", "root.tz"))
        self.assertEqual(len(skeleton.rest_pose), sim.num_dofs)
        self.assertEqual(skeleton.parents[0], -1)
        self.assertEqual(len(skeleton.parents), len(skeleton.joint_names))
        self.assertTrue(all(0 <= p < j for j, p in enumerate(skeleton.parents) if j > 0))

    def test_subscribe_yields_named_dofs_as_numpy_with_every_stamp(self):
        skeleton = self.client.skeleton("sim")
        poses = list(self.client.subscribe("sim", queue_size=256, max_poses=40))
        self.assertEqual(len(poses), 40)
        previous = None
        for pose in poses:
            self.assertEqual(pose.actor, "sim")
            self.assertEqual(pose.dof_names, skeleton.dof_names)
            self.assertIsInstance(pose.dof_values, numpy.ndarray)
            self.assertEqual(pose.dof_values.shape, (len(skeleton.dof_names),))
            # The root's transform is its translation DOFs (the root has no offset of its own).
            self.assertEqual(pose.root_translation_m,
                             (pose["root.tx"], pose["root.ty"], pose["root.tz"]))
            self.assertAlmostEqual(math.sqrt(sum(q * q for q in pose.root_rotation)), 1.0,
                                   places=9)
            self.assertGreater(pose["root.ty"], 0.5)  # the hips of a walking adult
            self.assertLess(pose["root.ty"], 1.3)
            t = pose.times
            stamps = [t.capture_ns, t.received_ns, t.dequeued_ns, t.solved_ns, t.sent_ns,
                      t.client_received_ns]
            self.assertGreater(t.capture_ns, 1_600_000_000 * 10**9)
            self.assertEqual(stamps, sorted(stamps), "stage order of pose %d" % pose.sequence)
            self.assertGreater(pose.latency_s, 0.0)
            self.assertLess(pose.latency_s, 5.0)
            self.assertEqual(pose.sites_valid + pose.sites_missing, 6)
            self.assertGreater(pose.solver_iterations, 0)
            self.assertGreater(pose.synth_total_s, 0.0)
            if previous is not None:
                self.assertGreater(pose.sequence, previous.sequence)
                self.assertEqual(pose.delivered_total, previous.delivered_total + 1)
                self.assertEqual(pose.missed_total, previous.missed_total + pose.missed)
            previous = pose
        with self.assertRaises(KeyError) as raised:
            poses[0]["nose.rx"]
        self.assertIn("'nose.rx' is not a DOF of sim's skeleton", str(raised.exception))

    def test_publish_acks_every_frame_and_its_poses_arrive(self):
        self.client.create_actor("py")
        received = []
        subscribed = threading.Event()

        def subscribe():
            for pose in self.client.subscribe("py", queue_size=1024, max_poses=20):
                subscribed.set()
                received.append(pose)

        thread = threading.Thread(target=subscribe, daemon=True)
        thread.start()
        wait_for(lambda: self.client.actor("py").subscribers == 1, 30, "the subscription")
        t0 = time.time_ns()
        frames = [standing_frame(t0 + i * 25_000_000, dx=0.001 * i) for i in range(30)]
        bad = standing_frame(t0 + 30 * 25_000_000)
        bad.sites[2].orientation = (0.5, 0.0, 0.0, 0.0)  # |q| = 0.5
        result = self.client.publish("py", frames + [bad], rate_hz=40)
        self.assertEqual(result.sent, 31)
        self.assertEqual(result.accepted, 30)
        self.assertEqual(result.rejected, 1)
        sequence, reason, message = result.rejects[0]
        self.assertEqual(sequence, 31)
        self.assertEqual(reason, "REJECT_REASON_NON_UNIT_QUATERNION")
        self.assertIn("site 2", message)
        thread.join(timeout=60)
        self.assertFalse(thread.is_alive(), "fewer than 20 poses of 30 accepted frames")
        self.assertEqual(len(received), 20)
        for pose in received:
            self.assertIn(pose.sequence, range(1, 31))
            self.assertEqual(pose.sites_valid, 6)
            self.assertEqual(pose.times.capture_ns, t0 + (pose.sequence - 1) * 25_000_000)
        self.assertEqual(self.client.actor("py").frames_received, 30)
        self.assertEqual(self.client.actor("py").frames_rejected, 1)
        with self.assertRaises(ValueError) as raised:
            self.client.publish("py", [posecast.SensorFrame(standing_frame().sites[:5])])
        self.assertIn("expected 6 site readings", str(raised.exception))

    def test_takes_download_is_the_servers_file(self):
        started = self.client.start_take("sim", "py-take")
        self.assertEqual(started.state, "recording")
        wait_for(lambda: self.client.takes("sim")[0].frames >= 20, 30, "20 frames in the take")
        stopped = self.client.stop_take("py-take")
        self.assertEqual(stopped.state, "complete")
        listed = {t.take: t for t in self.client.takes()}
        self.assertIn("py-take", listed)
        files = dict(listed["py-take"].files)
        self.assertIn("motion.bvh", files)
        path = os.path.join(self.dir.name, "motion.bvh")
        size = self.client.download_take("py-take", "motion.bvh", path)
        self.assertEqual(size, files["motion.bvh"])
        with open(path, "rb") as got, \
                open(os.path.join(self.takes_dir, "py-take", "motion.bvh"), "rb") as want:
            self.assertEqual(got.read(), want.read())
        self.assertFalse(os.path.exists(path + ".part"))
        with open(path) as f:
            text = f.read()
        frames = int(re.search(r"Frames:\s*(\d+)", text).group(1))
        self.assertGreaterEqual(frames, stopped.frames)

    def test_errors_name_the_call_and_the_status(self):
        with self.assertRaises(posecast.Error) as raised:
            self.client.actor("nobody")
        self.assertEqual(raised.exception.code, "NOT_FOUND")
        self.assertIn("GetActor: NOT_FOUND", str(raised.exception))
        self.assertIn("nobody", str(raised.exception))
        with self.assertRaises(posecast.Error) as raised:
            self.client.download_take("no-such-take", "motion.bvh",
                                      os.path.join(self.dir.name, "x.bvh"))
        self.assertEqual(raised.exception.code, "NOT_FOUND")
        closed = posecast.Client("127.0.0.1:1", timeout_s=1)
        with self.assertRaises(posecast.Error) as raised:
            closed.health()
        self.assertIn(raised.exception.code, ("UNAVAILABLE", "DEADLINE_EXCEEDED"))
        closed.close()

    def test_the_example_prints_live_latency(self):
        run = subprocess.run([sys.executable, EXAMPLE, "--server", self.address, "--actor", "sim",
                              "--count", "60"], capture_output=True, text=True, timeout=60,
                             env=dict(os.environ))
        self.assertEqual(run.returncode, 0, run.stderr)
        lines = run.stdout.strip().splitlines()
        self.assertRegex(lines[0], r"^sim: \d+ poses/s latency p50 [\d.]+ ms p99 [\d.]+ ms")
        total = re.match(r"total sim: (\d+) poses, latency p50 ([\d.]+) ms p99 ([\d.]+) ms "
                         r"max ([\d.]+) ms$", lines[-1])
        self.assertIsNotNone(total, lines[-1])
        self.assertEqual(int(total.group(1)), 60)
        p50, p99, worst = (float(total.group(k)) for k in (2, 3, 4))
        self.assertGreater(p50, 0.0)
        self.assertLessEqual(p50, p99)
        self.assertLessEqual(p99, worst)
        self.assertLess(worst, 5000.0)


if __name__ == "__main__":
    unittest.main(verbosity=2)
