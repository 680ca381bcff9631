"""The rostest items of conftest.py judge rostest by its JUnit XML: these tests feed hand-written
result files (in rostest's own layout) to the reader and check what it concludes."""
import importlib.util
import os

# The workspace's root conftest.py, by path: other test folders (firmware/) have a conftest of
# their own, and a plain ``import conftest`` would find whichever pytest loaded first.
_SPEC = importlib.util.spec_from_file_location(
    'workspace_conftest', os.path.join(os.path.dirname(os.path.dirname(
        os.path.abspath(__file__))), 'conftest.py'))
conftest = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(conftest)

SUMMARY = ('<?xml version="1.0" encoding="utf-8"?><testsuite errors="0" failures="%d" '
           'name="unittest.suite.TestSuite" tests="1"><testcase classname="rostest.runner.RosTest" '
           'name="testnode">%s</testcase></testsuite>')
CASES = ('<?xml version="1.0" encoding="utf-8"?><testsuite errors="0" failures="%d" name="s" '
         'tests="%d">%s</testsuite>')


def _write(directory, name, text):
    package = directory / 'mecanum_base'
    package.mkdir(exist_ok=True)
    (package / name).write_text(text)


def test_passing_run_counts_the_test_nodes_cases(tmp_path):
    _write(tmp_path, 'rostest-base_node.xml', SUMMARY % (0, ''))
    _write(tmp_path, 'rosunit-base_node_rostest.xml', CASES % (
        0, 2, '<testcase classname="T" name="a"/><testcase classname="T" name="b"/>'))
    summaries, cases, failed = conftest.read_rostest_results(str(tmp_path))
    assert len(summaries) == 1 and cases == 2 and failed == []


def test_failed_case_is_reported_with_its_message(tmp_path):
    _write(tmp_path, 'rostest-base_node.xml', SUMMARY % (0, ''))
    _write(tmp_path, 'rosunit-base_node_rostest.xml', CASES % (
        1, 1, '<testcase classname="T" name="a"><failure message="4.0 != 5.0">trace'
              '</failure></testcase>'))
    _, cases, failed = conftest.read_rostest_results(str(tmp_path))
    assert cases == 1 and len(failed) == 1 and 'T.a: failure 4.0 != 5.0' in failed[0]


def test_test_node_without_results_fails_in_the_summary(tmp_path):
    _write(tmp_path, 'rostest-base_node.xml', SUMMARY % (
        1, '<failure message="test [base_node_rostest] did not generate test results"/>'))
    summaries, cases, failed = conftest.read_rostest_results(str(tmp_path))
    assert summaries and cases == 0 and 'did not generate test results' in failed[0]


def test_unreadable_file_is_a_failure(tmp_path):
    _write(tmp_path, 'rosunit-x.xml', '<testsuite tests="3"')
    _, cases, failed = conftest.read_rostest_results(str(tmp_path))
    assert cases == 0 and 'unreadable result file' in failed[0]
