"""Workspace-wide pytest configuration: every rostest launch file (``*.test``) becomes a test item.

``make test`` runs pytest once over the packages' unit tests and the integration tests, so the
run ends with pytest's own summary line. A ``.test`` item runs ``rostest`` on the file (a fresh
ROS master on a free port each time) with its results written to a fresh directory, and reads
rostest's JUnit XML there: ``rostest-<name>.xml`` (one case per ``<test>`` node: did it run and
report) and the ``rosunit-*.xml`` of each test node (the actual test cases). The item passes only
when rostest exits 0, no case failed or erred, and at least one test case ran; on failure it shows
the failed cases, rostest's output and where the node logs are.
"""
import os
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ElementTree

import pytest

ROSTEST_TIMEOUT_S = float(os.environ.get('ROSTEST_TIMEOUT_S', '400'))
# The package name rostest files the workspace-level tests (test/, in no package) under.
WORKSPACE_PACKAGE = 'mecanum_workspace'


def pytest_collect_file(parent, file_path):
    if file_path.suffix == '.test' and file_path.is_file():
        return RostestFile.from_parent(parent, path=file_path)
    return None


def _inside_package(path):
    for parent in path.parents:
        if (parent / 'package.xml').is_file():
            return True
    return False


class RostestFile(pytest.File):
    def collect(self):
        yield RostestItem.from_parent(self, name=self.path.name)


class RostestFailure(Exception):
    pass


def read_junit(path):
    """(tests, failed case descriptions) of one JUnit XML file; a missing or unreadable file is
    one failure."""
    try:
        root = ElementTree.parse(path).getroot()
    except (OSError, ElementTree.ParseError) as error:
        return 0, ['%s: unreadable result file (%s)' % (os.path.basename(path), error)]
    suites = [root] if root.tag == 'testsuite' else list(root.iter('testsuite'))
    tests = 0
    failed = []
    for suite in suites:
        tests += int(suite.get('tests', '0'))
        for case in suite.iter('testcase'):
            for problem in list(case.findall('failure')) + list(case.findall('error')):
                text = (problem.get('message') or problem.text or '').strip()
                failed.append('%s.%s: %s %s' % (case.get('classname', ''), case.get('name', ''),
                                                problem.tag, text[:2000]))
    return tests, failed


def read_rostest_results(results_dir):
    """(rostest summary files, test cases run, failed case descriptions) under ``results_dir``."""
    summaries, cases, failed = [], 0, []
    for dirpath, _, names in os.walk(results_dir):
        for name in sorted(names):
            if not name.endswith('.xml'):
                continue
            path = os.path.join(dirpath, name)
            tests, problems = read_junit(path)
            failed += problems
            if name.startswith('rostest-'):
                summaries.append(path)
            else:
                cases += tests
    return summaries, cases, failed


class RostestItem(pytest.Item):
    def runtest(self):
        results_dir = tempfile.mkdtemp(prefix='rostest_results_')
        try:
            self._run(results_dir)
        finally:
            shutil.rmtree(results_dir, ignore_errors=True)

    def _run(self, results_dir):
        cmd = ['rostest', '--results-base-dir', results_dir,
               '--results-filename', self.path.stem + '.xml']
        if not _inside_package(self.path):
            # Workspace-level integration tests (test/) belong to no package: rostest needs one
            # for its result file names, so they are filed under the workspace directory.
            cmd += ['--package=%s' % WORKSPACE_PACKAGE, '--pkgdir=%s' % self.path.parent]
        try:
            proc = subprocess.run(
                cmd + [str(self.path)], stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT, timeout=ROSTEST_TIMEOUT_S, check=False,
                universal_newlines=True)
        except subprocess.TimeoutExpired as exc:
            raise RostestFailure('rostest timed out after %.0f s\n%s' % (
                ROSTEST_TIMEOUT_S, exc.output or '')) from exc
        summaries, cases, failed = read_rostest_results(results_dir)
        problems = []
        if proc.returncode != 0:
            problems.append('rostest exit code %d' % proc.returncode)
        if not summaries:
            problems.append('rostest wrote no result file')
        if cases == 0:
            problems.append('no test case ran')
        if failed:
            problems.append('%d failed: %s' % (len(failed), '\n  '.join([''] + failed)))
        if problems:
            raise RostestFailure('%s (%d test cases)\n%s' % (
                '; '.join(problems), cases, proc.stdout[-12000:]))

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, RostestFailure):
            return '%s\n(node logs: ~/.ros/log/latest/)' % excinfo.value
        return super().repr_failure(excinfo)

    def reportinfo(self):
        return self.path, 0, 'rostest %s' % self.path.name
