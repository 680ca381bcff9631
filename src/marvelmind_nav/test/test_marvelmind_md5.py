"""Wire compatibility of marvelmind_nav with the upstream driver (marvelmind_nav 1.0.13).

The expected values are embedded here on purpose: the repository must test without ../shared.
- md5: what ``rosmsg md5 marvelmind_nav/<name>`` prints for upstream 1.0.13; a publisher and a
  subscriber connect only when these match.
- sha256: of each .msg file's bytes, so that even a change the md5 rule ignores (a comment, a
  trailing blank line) is caught: the message_definition in bags and connection headers is the
  file's text.
"""
import hashlib
import os
import subprocess

import pytest

PKG_DIR = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))

EXPECTED = {
    # name: (md5 as rosmsg prints it, sha256 of the .msg file, size in bytes)
    'hedge_pos': ('5d7dc3e9efe3ead353f74615346c8145',
                  '22dfd9ed77478fb0e8ea77609cc4df77262b1fd81e3040935a33f2b0d4cb1b9e', 67),
    'hedge_pos_a': ('674512ab330b329e8180ed5adabac64b',
                    'bbdef40977e50c9ab3fce4f355f0fd8f15aa36b267e4f61cb16f7bc6e3f76082', 81),
    'hedge_pos_ang': ('757a5c747784795643dfe2d2ca2ac03e',
                      '65a444e5c853d1c304907a78a86c307eeadda4ec7bd3e8f0e548f3523b07e60e', 95),
    'beacon_pos_a': ('2ebe9b8512406c92c2dbfed7a627f03c',
                     '5a99c9a57ab8cfa07de0d5da3c9454988fb8785bb50db28ffd94b65f6b1faa1b', 50),
    'hedge_imu_raw': ('809304d028f09940bd722db544d5d2e8',
                      '4d0338c1764a19464748dfe762b5393b538fa704a76e5c7f248473642774995e', 142),
    'hedge_imu_fusion': ('80fa4231724bd716826855f463bf5400',
                         '7835fd30ec55c620cb8db138ffcf6714e994bf82a466bcf56f023128c4474492', 166),
    'beacon_distance': ('0961792211a42c14a3b38a49e24931f3',
                        'bdb6268ecc61c35da195a9cd317e54676385a7f2431c30f2ce7f33ffe250b1ee', 60),
    'hedge_telemetry': ('71969b1e6d7b7ffa3f313a22d80cf863',
                        '3d5b820545fc4ac477e1f9ec9aa40f7eb9e03dd1b0b56b90884eb0b3c5bb1727', 39),
    'hedge_quality': ('32c7aef52b6208c1c5cea12793225e6e',
                      '8ba88179dc4d91b8e4d98f74a11d00a4853c8a3de73234b45de17da12831d8bf', 37),
    'marvelmind_waypoint': ('c0d0bd68d8638aec15ccca2e2f6be8d8',
                            '955299fc83ca86fab309976da7897c92c79db781e4c41350926ec0153e49fbfa', 94),
}
NAMES = sorted(EXPECTED)


def test_package_has_exactly_the_upstream_messages():
    files = sorted(f[:-4] for f in os.listdir(os.path.join(PKG_DIR, 'msg')) if f.endswith('.msg'))
    assert files == NAMES


@pytest.mark.parametrize('name', NAMES)
def test_msg_file_is_byte_identical_to_upstream(name):
    with open(os.path.join(PKG_DIR, 'msg', name + '.msg'), 'rb') as f:
        data = f.read()
    assert len(data) == EXPECTED[name][2]
    assert hashlib.sha256(data).hexdigest() == EXPECTED[name][1]


@pytest.mark.parametrize('name', NAMES)
def test_md5_of_source_file_by_genmsg_rule(name):
    genmsg = pytest.importorskip('genmsg')
    from genmsg import msg_loader, gentools
    ctx = msg_loader.MsgContext.create_default()
    spec = msg_loader.load_msg_from_file(
        ctx, os.path.join(PKG_DIR, 'msg', name + '.msg'), 'marvelmind_nav/' + name)
    assert gentools.compute_md5(ctx, spec) == EXPECTED[name][0]
    del genmsg


@pytest.mark.parametrize('name', NAMES)
def test_generated_python_class_md5_and_type(name):
    import marvelmind_nav.msg as msgs
    cls = getattr(msgs, name)
    assert cls._md5sum == EXPECTED[name][0]
    assert cls._type == 'marvelmind_nav/' + name


def test_rosmsg_md5_prints_upstream_values():
    out = subprocess.run(
        ['/usr/bin/python3', '-c',
         'import sys, rosmsg\n'
         'for n in sys.argv[1:]:\n'
         '    print(n, rosmsg.rosmsg_md5(rosmsg.MODE_MSG, "marvelmind_nav/" + n))\n'] + NAMES,
        stdout=subprocess.PIPE, check=True, universal_newlines=True).stdout
    got = dict(line.split() for line in out.strip().splitlines())
    assert got == {n: EXPECTED[n][0] for n in NAMES}


def test_rosmsg_command_line_agrees():
    out = subprocess.run(['rosmsg', 'md5', 'marvelmind_nav/hedge_pos_ang'],
                         stdout=subprocess.PIPE, check=True, universal_newlines=True).stdout
    assert out.strip() == EXPECTED['hedge_pos_ang'][0]
