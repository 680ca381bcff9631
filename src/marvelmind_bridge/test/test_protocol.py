"""Unit tests of marvelmind_bridge.driver.protocol against the worked frames of NOTES.md section 5.11."""
import random
import struct

import pytest

from marvelmind_bridge.driver import protocol as p

from marvelmind_vectors import FRAME_0001, FRAME_0011, FRAME_0012, FRAME_0081
ALL_VECTORS = [FRAME_0011, FRAME_0081, FRAME_0001, FRAME_0012]


def decode_one(frame):
    parser = p.StreamParser()
    packets = parser.feed(frame)
    assert len(packets) == 1, parser.counters
    return packets[0]


def test_crc_check_value_and_zero_over_whole_frame():
    assert p.crc16_modbus(b'123456789') == 0x4B37
    for frame in ALL_VECTORS:
        assert p.crc16_modbus(frame) == 0


def test_vector_0011_decodes_to_stated_values():
    pos = decode_one(FRAME_0011)
    assert isinstance(pos, p.HedgePosition)
    assert (pos.code, pos.timestamp, pos.x_mm, pos.y_mm, pos.z_mm) == (0x11, 1000, 1234, -567, 890)
    assert (pos.flags, pos.address, pos.orientation_word) == (0x02, 5, 0x2000)
    assert pos.time_since_emission_ms == 12
    assert pos.x_m == pytest.approx(1.234) and pos.y_m == pytest.approx(-0.567)
    assert pos.z_m == pytest.approx(0.890)
    assert pos.latency_s == pytest.approx(0.012)
    assert pos.coordinates_available and not pos.is_for_other_hedgehog
    # bit 13 "orientation not applicable" is dropped like upstream: angle 0.0 degrees
    assert pos.angle_deg == 0.0
    assert pos.upstream_timestamp_ms == 1000


def test_vector_0081_decodes_realtime_timestamp():
    pos = decode_one(FRAME_0081)
    assert pos.code == 0x81 and pos.timestamp == 1700000000123
    assert (pos.x_mm, pos.y_mm, pos.z_mm, pos.flags, pos.address) == (1234, -567, 890, 2, 5)
    assert pos.time_since_emission_ms == 12 and pos.upstream_timestamp_ms == 1700000000123


def test_vector_0001_decodes_cm_to_mm():
    pos = decode_one(FRAME_0001)
    assert pos.code == 0x01 and pos.timestamp == 1000
    assert (pos.x_mm, pos.y_mm, pos.z_mm) == (1230, -570, 890)
    assert pos.x_m == pytest.approx(1.23) and pos.y_m == pytest.approx(-0.57)
    assert (pos.flags, pos.address, pos.orientation_word, pos.time_since_emission_ms) == \
        (2, 5, 0x2000, 12)


def test_vector_0012_decodes_two_beacons():
    packet = decode_one(FRAME_0012)
    assert isinstance(packet, p.StationaryBeacons)
    assert [(b.address, b.x_mm, b.y_mm, b.z_mm, b.flags) for b in packet.beacons] == \
        [(1, 0, 0, 2000, 0), (2, 5000, 0, 2000, 0)]
    assert packet.beacons[1].x_m == 5.0 and packet.beacons[1].z_m == 2.0


def test_encoders_reproduce_the_worked_frames():
    common = dict(address=5, x_mm=1234, y_mm=-567, z_mm=890, flags=0x02, orientation_word=0x2000,
                  time_since_emission_ms=12)
    assert p.encode_position(timestamp=1000, code=p.CODE_POSITION_MM, **common) == FRAME_0011
    assert p.encode_position(timestamp=1700000000123, code=p.CODE_POSITION_MM_REALTIME,
                             **common) == FRAME_0081
    assert p.encode_position(5, 1230, -570, 890, 1000, 0x02, 0x2000, 12,
                             code=p.CODE_POSITION_CM) == FRAME_0001
    assert p.encode_beacons([(1, 0, 0, 2000), (2, 5000, 0, 2000)]) == FRAME_0012
    with pytest.raises(ValueError):
        p.encode_position(5, 1234, 0, 0, 0, code=p.CODE_POSITION_CM)


def test_upstream_timestamp_conversion_for_old_firmware():
    # flags bit 1 clear: 1/64 s units; hedge_pos(_a) get x 15.625 truncated, hedge_pos_ang as is
    pos = decode_one(p.encode_position(5, 0, 0, 0, 3, flags=0x00, code=p.CODE_POSITION_MM))
    assert pos.timestamp == 3
    assert pos.upstream_timestamp_ms == 46  # 46.875 truncated like C's double -> int64
    pos = decode_one(p.encode_position(5, 0, 0, 0, 64, flags=0x00, code=p.CODE_POSITION_MM))
    assert pos.upstream_timestamp_ms == 1000


@pytest.mark.parametrize('word, degrees', [
    (0x0000, 0.0), (1800, 180.0), (0x1000 | 905, 90.5), (0x2000 | 3599, 359.9), (0xF000 | 1, 0.1)])
def test_angle_is_decidegrees_of_low_12_bits(word, degrees):
    pos = decode_one(p.encode_position(5, 0, 0, 0, 0, orientation_word=word))
    assert pos.angle_deg == pytest.approx(degrees)


def test_flags_03_frame_is_decoded_and_marked_unavailable():
    frame = p.encode_position(5, 0, 0, 0, 5000, flags=0x03, code=p.CODE_POSITION_MM)
    pos = decode_one(frame)
    assert pos.flags == 0x03 and not pos.coordinates_available
    other = decode_one(p.encode_position(12, 1, 2, 3, 5000, flags=0x42))
    assert other.is_for_other_hedgehog and other.coordinates_available


def test_byte_by_byte_stream():
    parser = p.StreamParser()
    packets = []
    for byte in b''.join(ALL_VECTORS):
        packets += parser.feed(bytes([byte]))
    assert [type(x).__name__ for x in packets] == ['HedgePosition'] * 3 + ['StationaryBeacons']
    assert [x.code for x in packets] == [0x11, 0x81, 0x01, 0x12]
    assert parser.counters.frames_ok == 4 and parser.counters.resyncs == 0
    assert parser.pending_bytes == 0


def test_random_chunking_gives_same_packets():
    stream = b''.join(ALL_VECTORS * 5)
    rng = random.Random(7)
    for _ in range(20):
        parser = p.StreamParser()
        packets, i = [], 0
        while i < len(stream):
            n = rng.randint(1, 40)
            packets += parser.feed(stream[i:i + n])
            i += n
        assert [x.code for x in packets] == [0x11, 0x81, 0x01, 0x12] * 5


def test_garbage_between_frames_including_false_headers():
    garbage = [b'\x00\x13\x11', b'\xff\xff\xff', b'\xff\x47', b'\xff\x47\x11\x00\x16\x01\x02',
               b'\xff\x4a\x01\x02\x0c', b'\xff\x47\x99\x99\x03abc']
    stream = b''
    for g, frame in zip(garbage, ALL_VECTORS + ALL_VECTORS[:2]):
        stream += g + frame
    parser = p.StreamParser()
    packets = parser.feed(stream)
    assert [x.code for x in packets] == [0x11, 0x81, 0x01, 0x12, 0x11, 0x81]
    assert parser.counters.frames_ok == 6
    assert parser.counters.resyncs >= len(garbage)
    assert parser.counters.bytes_discarded >= sum(len(g) for g in garbage)


def test_bad_crc_frame_dropped_and_next_frame_decoded():
    bad = bytearray(FRAME_0011)
    bad[9] ^= 0x01  # X changes by 1 mm: only the CRC can tell
    parser = p.StreamParser()
    packets = parser.feed(bytes(bad) + FRAME_0081)
    assert [x.code for x in packets] == [0x81]
    assert parser.counters.crc_errors == 1 and parser.counters.frames_ok == 1
    bad_crc_byte = bytearray(FRAME_0001)
    bad_crc_byte[-1] ^= 0xFF
    assert parser.feed(bytes(bad_crc_byte)) == []
    assert parser.counters.crc_errors == 2


def test_good_frame_starting_inside_a_truncated_frame_is_found():
    # A frame cut short (e.g. unplugged mid-frame): its claimed length swallows the start of the
    # next frame; the CRC fails and the search restarts inside the swallowed bytes.
    truncated = FRAME_0081[:15]
    parser = p.StreamParser()
    packets = parser.feed(truncated + FRAME_0011 + FRAME_0001)
    assert [x.code for x in packets] == [0x11, 0x01]
    assert parser.counters.crc_errors == 1


def test_known_code_with_wrong_length_rejected_without_waiting():
    parser = p.StreamParser()
    wrong = p.build_frame(p.CODE_POSITION_MM, bytes(21))  # 0x0011 needs N = 22
    packets = parser.feed(wrong + FRAME_0011)
    assert [x.code for x in packets] == [0x11]
    assert parser.counters.length_errors == 1
    # beacons: N must be 1 + 14 n
    parser.feed(p.build_frame(p.CODE_BEACONS_MM, bytes([1]) + bytes(13)))
    assert parser.counters.length_errors == 2
    # a beacon count that disagrees with N is a decode error after a valid CRC
    assert parser.feed(p.build_frame(p.CODE_BEACONS_MM, bytes([2]) + bytes(14))) == []
    assert parser.counters.decode_errors == 1


def test_unknown_code_with_valid_crc_is_skipped_whole():
    unknown = p.build_frame(0x0099, b'\xff\x47\x11\x00')  # payload looks like a header start
    parser = p.StreamParser()
    packets = parser.feed(unknown + FRAME_0011)
    assert [x.code for x in packets] == [0x11]
    assert parser.counters.unknown_packets == 1 and parser.counters.crc_errors == 0


def test_realtime_packet_longer_than_documented_accepted():
    payload = FRAME_0081[5:-2] + b'\x00\x00'
    pos = decode_one(p.build_frame(p.CODE_POSITION_MM_REALTIME, payload))
    assert pos.timestamp == 1700000000123 and pos.x_mm == 1234


def test_reset_forgets_partial_frame():
    parser = p.StreamParser()
    parser.feed(FRAME_0011[:10])
    assert parser.pending_bytes == 10
    parser.reset()
    assert [x.code for x in parser.feed(FRAME_0001)] == [0x01]


def test_telemetry_from_hand_made_payload():
    payload = bytes([0x74, 0x0E, 0xC4, 0x05]) + bytes(12)  # 3700 mV, -60 dBm, address 5
    t = decode_one(p.build_frame(p.CODE_TELEMETRY, payload))
    assert (t.battery_mv, t.rssi_dbm, t.address) == (3700, -60, 5)
    assert t.battery_voltage_v == pytest.approx(3.7)
    assert p.encode_telemetry(3700, -60, 5) == p.build_frame(p.CODE_TELEMETRY, payload)


def test_quality_from_hand_made_payload():
    payload = bytes([7, 93, 2]) + bytes(13)
    q = decode_one(p.build_frame(p.CODE_QUALITY, payload))
    assert (q.address, q.quality_percent, q.geofencing_zone) == (7, 93, 2)


def test_distances_from_hand_made_payload():
    payload = (bytes([5])
               + bytes([1]) + struct.pack('<I', 2500) + b'\x00'
               + bytes([2]) + struct.pack('<I', 3100) + b'\x01'
               + bytes(6) + bytes(6)
               + struct.pack('<I', 123456) + struct.pack('<H', 33) + b'\x00')
    assert len(payload) == 32
    d = decode_one(p.build_frame(p.CODE_DISTANCES, payload))
    assert d.address_hedge == 5 and d.timestamp == 123456 and d.time_since_emission_ms == 33
    assert [(i.address_beacon, i.distance_m, i.flags) for i in d.filled_items] == \
        [(1, 2.5, 0), (2, 3.1, 1)]
    rt = decode_one(p.encode_distances(5, [(3, 1000)], 1700000000123, 40))
    assert rt.code == 0x84 and rt.timestamp == 1700000000123 and rt.time_since_emission_ms == 40
    assert [(i.address_beacon, i.distance_mm) for i in rt.filled_items] == [(3, 1000)]


def test_imu_raw_from_hand_made_payload():
    payload = struct.pack('<9h', 10, -20, 1000, 1, 2, -3, 100, 200, -300) + bytes([5]) + bytes(5)
    payload += struct.pack('<I', 777) + bytes([0x04]) + bytes(3)
    imu = decode_one(p.build_frame(p.CODE_IMU_RAW, payload))
    assert (imu.acc_x, imu.acc_y, imu.acc_z) == (10, -20, 1000)
    assert (imu.gyro_x, imu.gyro_y, imu.gyro_z) == (1, 2, -3)
    assert (imu.compass_x, imu.compass_y, imu.compass_z) == (100, 200, -300)
    assert (imu.address, imu.timestamp, imu.flags) == (5, 777, 4)
    rt = decode_one(p.encode_imu_raw((1, 2, 3), (4, 5, 6), (7, 8, 9), 5, 1700000000123))
    assert rt.code == 0x83 and rt.timestamp == 1700000000123 and rt.compass_z == 9


def test_imu_fusion_from_hand_made_payload():
    payload = struct.pack('<3i', 1500, -250, 100) + struct.pack('<4h', 7071, 0, 0, 7071)
    payload += struct.pack('<3h', 120, -30, 0) + struct.pack('<3h', 5, 6, -9810)
    payload += bytes([5, 0]) + struct.pack('<I', 4242) + bytes([0x08]) + bytes(3)
    assert len(payload) == 42
    f = decode_one(p.build_frame(p.CODE_IMU_FUSION, payload))
    assert (f.x_mm, f.y_mm, f.z_mm) == (1500, -250, 100)
    assert (f.qw, f.qx, f.qy, f.qz) == (7071, 0, 0, 7071)
    assert (f.vx_mm_s, f.vy_mm_s, f.vz_mm_s) == (120, -30, 0)
    assert (f.ax_mm_s2, f.ay_mm_s2, f.az_mm_s2) == (5, 6, -9810)
    assert (f.address, f.timestamp, f.flags) == (5, 4242, 8)
    rt = decode_one(p.encode_imu_fusion((1, 2, 3), (10000, 0, 0, 0), (4, 5, 6), (7, 8, 9), 5,
                                        1700000000123))
    assert rt.code == 0x85 and rt.timestamp == 1700000000123 and rt.az_mm_s2 == 9


def test_beacons_cm_packet():
    payload = bytes([1]) + struct.pack('<BhhhB', 3, 150, -20, 210, 0)
    b = decode_one(p.build_frame(p.CODE_BEACONS_CM, payload))
    assert [(x.address, x.x_mm, x.y_mm, x.z_mm) for x in b.beacons] == [(3, 1500, -200, 2100)]


def test_waypoint_request_and_ack():
    payload = bytes([6, 1, 3]) + struct.pack('<hhh', 150, -40, 0) + bytes(3)
    frame = p.build_frame(p.CODE_WAYPOINT, payload, packet_type=p.TYPE_REQUEST)
    assert frame[:2] == b'\xff\x4a'
    w = decode_one(frame)
    assert (w.movement_type, w.item_index, w.total_items) == (6, 1, 3)
    assert (w.param1, w.param2, w.param3) == (150, -40, 0)
    assert p.encode_waypoint(6, 1, 3, 150, -40, 0) == frame
    assert p.waypoint_ack(5) == bytes.fromhex('05 4a 01 02 a1 6f')  # NOTES.md 5.9


def test_payload_too_long_rejected():
    with pytest.raises(ValueError):
        p.build_frame(0x0001, bytes(256))
