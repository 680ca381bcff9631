"""Workspace-wide pytest configuration: every rostest launch file (``*.test``) becomes a test item.

``make test`` runs pytest once over the packages' unit tests and the integration tests, so the
run ends with pytest's own summary line. A ``.test`` item runs ``rostest`` on the file (a fresh
ROS master on a free port each time) and passes only when rostest reports success with at least
one test executed; on failure the item shows rostest's output and where the node logs are.
"""
import os
import re
import subprocess

import pytest

ROSTEST_TIMEOUT_S = float(os.environ.get('ROSTEST_TIMEOUT_S', '400'))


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


class RostestItem(pytest.Item):
    def runtest(self):
        cmd = ['rostest']
        if not _inside_package(self.path):
            # Workspace-level integration tests (test/) belong to no package: rostest needs one
            # for its result file names, so they are filed under the workspace directory.
            cmd += ['--package=mecanum_workspace', '--pkgdir=%s' % self.path.parent]
        try:
            proc = subprocess.run(
                cmd + [str(self.path)], stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT, timeout=ROSTEST_TIMEOUT_S, check=False,
                universal_newlines=True)
        except subprocess.TimeoutExpired as exc:
            raise RostestFailure('rostest timed out after %.0f s\n%s' % (
                ROSTEST_TIMEOUT_S, exc.output or '')) from exc
        out = proc.stdout
        tests = re.search(r'\* TESTS: (\d+)', out)
        ok = re.search(r'\* RESULT: SUCCESS', out)
        if proc.returncode != 0 or not ok or not tests or int(tests.group(1)) == 0:
            raise RostestFailure('rostest exit code %d, %s tests\n%s' % (
                proc.returncode, tests.group(1) if tests else 'no', out[-12000:]))

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, RostestFailure):
            return '%s\n(node logs: ~/.ros/log/latest/)' % excinfo.value
        return super().repr_failure(excinfo)

    def reportinfo(self):
        return self.path, 0, 'rostest %s' % self.path.name
