#!/usr/bin/env python3
"""scripts/check_layering.py on small trees: it passes what the rules allow and refuses, naming
file, line and rule, what they forbid."""
import pathlib
import subprocess
import sys
import tempfile
import unittest

SCRIPT = pathlib.Path(__file__).resolve().parents[2] / "scripts" / "check_layering.py"


def run(tree):
    with tempfile.TemporaryDirectory() as root:
        for name, text in tree.items():
            path = pathlib.Path(root) / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        result = subprocess.run([sys.executable, str(SCRIPT), "--root", root],
                                capture_output=True, text=True)
        return result.returncode, result.stdout


class CheckLayeringTest(unittest.TestCase):
    def test_allowed_includes_pass(self):
        code, out = run({
            "server/src/takes.cc": '#include "posecast/core/recording.h"\n'
                                   '#include "posecast/synth/solver.h"\n#include <grpcpp/grpcpp.h>\n'
                                   '#include "proto_fill.h"\n#include <vector>\n',
            "database_tools/src/solve.cc": '#include "posecast/is900/recording_decoder.h"\n',
            "sensor_agent/src/uplink.cc": '#include "posecast/client/client.h"\n',
        })
        self.assertEqual(code, 0, out)
        self.assertIn("3 files obey", out)

    def test_an_agent_header_in_the_server_is_refused(self):
        code, out = run({"server/src/takes.cc": '#include <string>\n#include "posecast/agent/recording.h"\n'})
        self.assertEqual(code, 1)
        self.assertIn("server/src/takes.cc:2: server may not include 'posecast/agent/recording.h' (agent)", out)

    def test_grpc_in_core_or_synth_is_refused(self):
        code, out = run({"core/src/a.cc": "#include <grpcpp/grpcpp.h>\n",
                         "synth/src/b.cc": '#include "posecast/v1/posecast.pb.h"\n'})
        self.assertEqual(code, 1)
        self.assertIn("core/src/a.cc:1: core may not include 'grpcpp/grpcpp.h' (grpc)", out)
        self.assertIn("synth/src/b.cc:1: synth may not include 'posecast/v1/posecast.pb.h' (grpc)", out)

    def test_reaching_into_a_private_folder_is_refused(self):
        code, out = run({"tests/core/x_test.cc": '#include "../../core/src/text_scanner.h"\n',
                         "tests/fuzz/y_fuzzer.cc": '#include "core/src/db_format.h"\n'})
        self.assertEqual(code, 1)
        self.assertIn("tests/core/x_test.cc:1: '../../core/src/text_scanner.h' reaches into another folder", out)
        self.assertIn("tests/fuzz/y_fuzzer.cc:1: 'core/src/db_format.h' reaches into another folder", out)

    def test_dbtools_may_not_use_the_agent_or_the_service(self):
        code, out = run({"database_tools/src/solve.cc": '#include "posecast/agent/is900_replay.h"\n'
                                                        '#include "posecast/server/takes.h"\n'})
        self.assertEqual(code, 1)
        self.assertEqual(out.count("dbtools may not include"), 2)

    def test_restricted_third_party_headers(self):
        code, out = run({"server/src/a.cc": "#include <flann/flann.hpp>\n",
                         "synth/src/knn.cc": "#include <flann/flann.hpp>\n"})
        self.assertEqual(code, 1)
        self.assertIn("server/src/a.cc:1: server may not include 'flann/flann.hpp' (only synth may)", out)
        self.assertNotIn("synth/src/knn.cc", out)


if __name__ == "__main__":
    unittest.main()
