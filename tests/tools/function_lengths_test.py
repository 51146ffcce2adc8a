#!/usr/bin/env python3
"""Self-test of scripts/function_lengths.py on a small fixture with known
function lengths (tests/tools/data/function_lengths)."""
import contextlib
import io
import os
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "scripts"))
import function_lengths  # noqa: E402

FIXTURE_ROOT = os.path.join(HERE, "data", "function_lengths")
FIXTURE = os.path.join(FIXTURE_ROOT, "sfm", "fixture.cc")


def run(*args):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = function_lengths.main(["--root", FIXTURE_ROOT, "--folders", "sfm", *args])
    return code, out.getvalue()


class FunctionLengthsTest(unittest.TestCase):
    def test_lengths_of_the_fixture(self):
        lengths = {name: last - first + 1 for name, first, last in function_lengths.functions_in_file(FIXTURE)}
        self.assertEqual(lengths, {
            "WithLambda": 4,            # the lambda counts toward it
            "WithRawString": 3,         # braces in a raw string do not count
            "Widget::Widget": 5,        # braced member initialiser before the body
            "Widget::Get": 1,
            "Widget::Inner::Twice": 1,
            "Widget2Operator": 3,
            "Long": 12,                 # local struct and "{" inside
        })

    def test_an_unlisted_long_function_fails(self):
        code, out = run("--max-lines", "10")
        self.assertEqual(code, 1)
        self.assertIn("sfm/fixture.cc:50: Long is 12 lines (limit 10)", out)

    def test_a_listed_function_passes_until_it_grows(self):
        with tempfile.TemporaryDirectory() as tmp:
            allow = os.path.join(tmp, "allow.txt")
            with open(allow, "w") as f:
                f.write("# comment\nsfm/fixture.cc Long 12\n")
            self.assertEqual(run("--max-lines", "10", "--allowlist", allow)[0], 0)
            with open(allow, "w") as f:
                f.write("sfm/fixture.cc Long 11\n")
            code, out = run("--max-lines", "10", "--allowlist", allow)
            self.assertEqual(code, 1)
            self.assertIn("Long grew to 12 lines (allowlist: 11)", out)

    def test_under_the_limit_passes(self):
        self.assertEqual(run("--max-lines", "12")[0], 0)

    def test_a_malformed_allowlist_is_refused(self):
        with tempfile.TemporaryDirectory() as tmp:
            allow = os.path.join(tmp, "allow.txt")
            with open(allow, "w") as f:
                f.write("sfm/fixture.cc Long\n")
            with self.assertRaises(SystemExit) as e:
                run("--allowlist", allow)
            self.assertIn("allow.txt:1: expected `path function lines`", str(e.exception))


if __name__ == "__main__":
    unittest.main()
