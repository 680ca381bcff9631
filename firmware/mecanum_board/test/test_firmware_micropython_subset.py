"""The modules that run on the Pico use only what MicroPython has: no CPython-only modules or syntax."""
import ast
import os

import pytest

FIRMWARE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ON_THE_BOARD = ['config.py', 'protocol.py', 'pid.py', 'encoder.py', 'watchdog.py', 'board.py',
                'hal_rp2.py', 'main.py']
# MicroPython built-ins used by the firmware, and the firmware's own modules.
ALLOWED_IMPORTS = {'math', 'time', 'sys', 'select', 'machine', 'rp2',
                   'config', 'protocol', 'pid', 'encoder', 'watchdog', 'board', 'hal_rp2'}


def parsed(name):
    with open(os.path.join(FIRMWARE_DIR, name)) as source:
        return ast.parse(source.read(), name)


@pytest.mark.parametrize('name', ON_THE_BOARD)
def test_imports_only_micropython_modules(name):
    for node in ast.walk(parsed(name)):
        if isinstance(node, ast.Import):
            modules = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            modules = [node.module]
        else:
            continue
        for module in modules:
            assert module.split('.')[0] in ALLOWED_IMPORTS, '%s imports %s' % (name, module)


@pytest.mark.parametrize('name', ON_THE_BOARD)
def test_no_cpython_only_syntax(name):
    for node in ast.walk(parsed(name)):
        where = '%s:%d' % (name, getattr(node, 'lineno', 0))
        # f-strings are in MicroPython 1.20 but not everywhere; the firmware formats with %
        assert not isinstance(node, ast.JoinedStr), '%s: f-string' % where
        assert not isinstance(node, (ast.AnnAssign, ast.Match)), '%s: annotation/match' % where
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            arguments = node.args.args + node.args.kwonlyargs
            assert node.returns is None and all(a.annotation is None for a in arguments), \
                '%s: annotations' % where
        if isinstance(node, ast.ClassDef):
            assert not node.decorator_list, '%s: class decorator (dataclass?)' % where
