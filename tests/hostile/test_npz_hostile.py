"""Crafted trajectory ``.npz`` files (issue 22, High item 4 and the Low items; issue 21 item 4).

``Trajectory.load`` checks the archive (members, compression, declared sizes) and every
array's header (shape, dtype) before it decompresses any data; a crafted meta, guidance
record or signal gives ONE SnakePinError naming the field, through the API and through
``snake-pin show``; strings from a file are printed with their control characters
escaped. And a run can be loaded back as named columns (``x_names``, ``to_dataframe``).
"""

from __future__ import annotations

import io
import json
import struct
import subprocess
import sys
import tracemalloc
import warnings
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest

import snake_pin
from snake_control.cli import main
from snake_control.cli.common import one_line, printable
from snake_pin import SnakePinError, Trajectory
from snake_pin.simulation import TrajectoryMeta, plant_record
from snake_pin.trajectory import MAX_SAMPLES, MAX_TRAJECTORY_BYTES, MAX_TRAJECTORY_VALUES

REPO = Path(__file__).resolve().parents[2]
N_T = 11
SPLINE = {"type": "Spline", "points": [[0, 0], [4, 1], [8, 0]], "closed": False, "samples": 16}
ESCAPES = "\x1b]0;pwned\x07\x1b[2J\u202eevil"


def _meta() -> dict:
    paper = snake_pin.load("paper")
    return TrajectoryMeta(
        plant=plant_record(paper),
        environment=paper.environment.describe(),
        controller={"type": "PathFollowingController", "guidance": {"path": dict(SPLINE)}},
        t_final=1.0,
    ).to_dict()


def _arrays(**changes) -> dict:
    t = np.linspace(0.0, 1.0, N_T)
    x = np.zeros((N_T, 6))
    x[:, 3] = np.pi / 2
    out = {"t": t, "x": x, "xdot": np.zeros((N_T, 6)), "z": np.zeros((N_T, 0)),
           "state_names": np.array([], dtype=str), "theta_ref": np.full(N_T, np.pi / 2),
           "meta": np.array(json.dumps(_meta()))}  # fmt: skip
    out.update(changes)
    return out


def _with_meta(change) -> dict:
    meta = _meta()
    change(meta)
    return _arrays(meta=np.array(json.dumps(meta)))


def _save(path: Path, arrays: dict, **kwargs) -> Path:
    np.savez(path, **arrays, **kwargs)
    return path


# ---------------------------------------------------------------------------------------
# crafted zips: members of a declared size, their data deflated zeros (tiny on disk)
# ---------------------------------------------------------------------------------------
_ZERO_BLOCK = bytes(1 << 20)
_ZERO_CRC: dict[tuple[int, int], int] = {}


def _npy_header(shape, descr: str = "<f8") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": descr, "fortran_order": False, "shape": tuple(shape)}
    )
    return buf.getvalue()


def _deflated(prefix: bytes, n_zeros: int, true_crc: bool) -> tuple[bytes, int]:
    """prefix + n_zeros zero bytes, deflated; and its CRC-32 (0 unless true_crc)."""
    c = zlib.compressobj(6, zlib.DEFLATED, -15)
    parts = [c.compress(prefix), c.flush(zlib.Z_FULL_FLUSH)]
    whole, rest = divmod(n_zeros, len(_ZERO_BLOCK))
    if whole:
        block = c.compress(_ZERO_BLOCK) + c.flush(zlib.Z_FULL_FLUSH)  # the same every time
        parts.append(block * whole)
    parts.append(c.compress(bytes(rest)) + c.flush())
    crc = 0
    if true_crc:
        key = (zlib.crc32(prefix), n_zeros)
        if key not in _ZERO_CRC:
            crc = key[0]
            for _ in range(whole):
                crc = zlib.crc32(_ZERO_BLOCK, crc)
            _ZERO_CRC[key] = zlib.crc32(bytes(rest), crc)
        crc = _ZERO_CRC[key]
    return b"".join(parts), crc


def _zip(path: Path, members: dict, true_crc: bool = True) -> Path:
    """A zip of ``{name: (npy header, bytes of zero data)}``, each member deflated."""
    out, directory = bytearray(), bytearray()
    for name, (prefix, n_zeros) in members.items():
        data, crc = _deflated(prefix, n_zeros, true_crc)
        raw, size = name.encode(), len(prefix) + n_zeros
        head = struct.pack("<4s2B4HL2L2H", b"PK\x03\x04", 20, 0, 0, 8, 0, 0x21,
                           crc, len(data), size, len(raw), 0)  # fmt: skip
        directory += struct.pack("<4s4B4HL2L5H2L", b"PK\x01\x02", 20, 3, 20, 0, 0, 8, 0,
                                 0x21, crc, len(data), size, len(raw), 0, 0, 0, 0, 0,
                                 len(out))  # fmt: skip
        directory += raw
        out += head + raw + data
    n = len(members)
    end = struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, n, n, len(directory), len(out), 0)
    path.write_bytes(bytes(out + directory + end))
    return path


def _small_members(t_len: int = N_T) -> dict:
    arrays = _arrays(t=np.linspace(0, 1, t_len))
    members = {}
    for name, value in arrays.items():
        buf = io.BytesIO()
        np.lib.format.write_array(buf, np.asarray(value))
        members[f"{name}.npy"] = buf.getvalue()
    return members


def test_a_zip_bomb_of_2e7_samples_is_refused_before_decompressing(tmp_path):
    """A whole trajectory, 1.5 MB on disk and 1.44 GB of valid deflated data (correct
    CRCs): refused by its declared sizes and headers, with no data decompressed."""
    n = 20_000_000
    small = _small_members()
    members = {"t.npy": (_npy_header((n,)), 8 * n),
               "x.npy": (_npy_header((n, 4)), 32 * n),
               "xdot.npy": (_npy_header((n, 4)), 32 * n),
               "z.npy": (_npy_header((n, 0)), 0),
               "state_names.npy": (small["state_names.npy"], 0),
               "meta.npy": (small["meta.npy"], 0)}  # fmt: skip
    path = _zip(tmp_path / "bomb.npz", members)
    assert path.stat().st_size < 3_000_000
    with zipfile.ZipFile(path) as zf:  # a well-formed archive (zipfile agrees)
        assert sum(i.file_size for i in zf.infolist()) > 1.2e9
    tracemalloc.start()
    try:
        with pytest.raises(SnakePinError, match="cannot read trajectory") as e:
            Trajectory.load(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert "1,000,000,000" in str(e.value) or f"{MAX_SAMPLES:,}" in str(e.value)
    assert peak < 20e6, f"peak {peak / 1e6:.0f} MB"


def test_declared_sizes_over_the_byte_cap_are_refused_by_the_directory(tmp_path):
    n = 1_000_000
    members = {"t.npy": (_npy_header((n,)), 8 * n),
               "x.npy": (_npy_header((n, 100)), 800 * n),
               "xdot.npy": (_npy_header((n, 100)), 800 * n)}  # fmt: skip
    path = _zip(tmp_path / "big.npz", members, true_crc=False)
    tracemalloc.start()
    try:
        with pytest.raises(SnakePinError, match="bytes uncompressed, more than 1,000,000,000"):
            Trajectory.load(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5e6 and MAX_TRAJECTORY_BYTES == 1_000_000_000


def test_more_numbers_than_the_cap_are_refused_by_the_headers(tmp_path):
    """Under the byte cap as int8, over MAX_TRAJECTORY_VALUES once loaded as numbers."""
    members = {k: (v, 0) for k, v in _small_members().items()}
    k = MAX_TRAJECTORY_VALUES // N_T + 1
    members["counts.npy"] = (_npy_header((N_T, k), "|i1"), N_T * k)
    path = _zip(tmp_path / "values.npz", members)
    with pytest.raises(SnakePinError, match=f"more than {MAX_TRAJECTORY_VALUES:,}"):
        Trajectory.load(path)


def test_a_header_that_does_not_match_its_member_size_is_refused(tmp_path):
    members = {k: (v, 0) for k, v in _small_members().items()}
    members["t.npy"] = (_npy_header((5_000_000,)), 0)  # 40 MB declared, none there
    with pytest.raises(SnakePinError, match="header declares 40,000,000 bytes"):
        Trajectory.load(_zip(tmp_path / "liar.npz", members))


def test_a_negative_dimension_is_refused(tmp_path):
    members = {k: (v, 0) for k, v in _small_members().items()}
    members["theta_ref.npy"] = (_npy_header((-11, -1)), 88)  # a size of 11, as declared
    with pytest.raises(SnakePinError, match="'theta_ref' has a negative dimension"):
        Trajectory.load(_zip(tmp_path / "negative.npz", members))


def _patched(path: Path, flag_bits: int | None = None, method: int | None = None) -> Path:
    """Set the flag bits or compression method of every member (local and central)."""
    data = bytearray(path.read_bytes())
    for signature, flags_at in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        at = data.find(signature)
        while at >= 0:
            if flag_bits is not None:
                data[at + flags_at : at + flags_at + 2] = struct.pack("<H", flag_bits)
            if method is not None:
                data[at + flags_at + 2 : at + flags_at + 4] = struct.pack("<H", method)
            at = data.find(signature, at + 4)
    path.write_bytes(bytes(data))
    return path


def _bzip2(path: Path) -> Path:
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_BZIP2) as zf:
        for name, value in _small_members().items():
            zf.writestr(name, value)
    return path


ARCHIVES = {
    # name: (make(tmp_path) -> path, fragment of the message)
    "encrypted": (lambda d: _patched(_save(d / "e.npz", _arrays()), flag_bits=1), "encrypted"),
    "method_99_aes": (
        lambda d: _patched(_save(d / "m.npz", _arrays()), method=99),
        "compression method 99",
    ),
    "bzip2": (lambda d: _bzip2(d / "b.npz"), "compression method 12"),
    "object_array": (
        lambda d: _save(
            d / "o.npz", _arrays(x=np.empty((N_T, 6), dtype=object)), allow_pickle=True
        ),  # fmt: skip
        "holds Python objects",
    ),
    "x_complex": (lambda d: _save(d / "c.npz", _arrays(x=np.zeros((N_T, 6), complex))), "x must"),
    "x_bool": (lambda d: _save(d / "b.npz", _arrays(x=np.zeros((N_T, 6), bool))), "x must"),
    "x_datetime": (
        lambda d: _save(d / "d.npz", _arrays(x=np.zeros((N_T, 6), "datetime64[s]"))),
        "x must hold real numbers",
    ),
    "x_structured": (
        lambda d: _save(d / "s.npz", _arrays(x=np.zeros((N_T, 6), [("a", "f8")]))),
        "x must hold real numbers",
    ),
    "signal_complex": (
        lambda d: _save(d / "sc.npz", _arrays(theta_ref=np.zeros(N_T, complex))),
        "theta_ref must hold real numbers",
    ),
    "x_2000_columns": (
        lambda d: _save(d / "w.npz", _arrays(x=np.zeros((N_T, 2000)), xdot=np.zeros((N_T, 2000)))),
        "2 <= N <= 1000",
    ),
    "t_nan": (
        lambda d: _save(d / "n.npz", _arrays(t=np.r_[0.0, np.nan, np.linspace(0.2, 1, 9)])),
        "t is not finite at sample 1",
    ),
    "t_not_increasing": (lambda d: _save(d / "i.npz", _arrays(t=np.zeros(N_T))), "not increasing"),
    "no_samples": (
        lambda d: _save(
            d / "z.npz",
            _arrays(
                t=np.zeros(0),
                x=np.zeros((0, 6)),
                xdot=np.zeros((0, 6)),
                z=np.zeros((0, 0)),
                theta_ref=np.zeros(0),
            ),
        ),  # fmt: skip
        "1 <= T",
    ),
    "a_member_not_an_array": (
        lambda d: _with_member(_save(d / "r.npz", _arrays()), "notes.txt", b"x" * 100),
        "not an array (.npy)",
    ),
    "an_array_twice": (
        lambda d: _with_member(_save(d / "2.npz", _arrays()), "t.npy", _small_members()["t.npy"]),
        "'t' is in the archive twice",
    ),
    "design_a_list": (
        lambda d: _save(d / "dl.npz", _with_meta(lambda m: m["plant"].update(design=[1, 2]))),
        "plant 'design' must be a JSON object",
    ),
    "design_a_string": (
        lambda d: _save(d / "ds.npz", _with_meta(lambda m: m["plant"].update(design="paper"))),
        "plant 'design' must be a JSON object",
    ),
    "design_unknown_field": (
        lambda d: _save(d / "du.npz", _with_meta(lambda m: m["plant"]["design"].update(evil=1))),
        "unknown fields 'evil'",
    ),
    "head_not_tip_or_root": (
        lambda d: _save(d / "h.npz", _with_meta(lambda m: m["plant"].update(head="neck"))),
        "plant 'head' must be 'tip' or 'root'",
    ),
}


def _with_member(path: Path, name: str, data: bytes) -> Path:
    with zipfile.ZipFile(path, "a") as zf, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile warns of a duplicate name
        zf.writestr(name, data)
    return path


@pytest.mark.parametrize("case", sorted(ARCHIVES))
def test_a_crafted_archive_is_one_named_error(case, tmp_path):
    make, fragment = ARCHIVES[case]
    path = make(tmp_path)
    with pytest.raises(SnakePinError, match="cannot read trajectory") as e:
        Trajectory.load(path)
    assert fragment in str(e.value)
    assert "\n" not in str(e.value)


def test_a_crafted_meta_made_in_memory_fails_in_rebuild_plant():
    for plant, fragment in (
        ({"design": [1, 2]}, "plant 'design' must be"),
        ({"design": "paper"}, "plant 'design' must be"),
        ({"design": {"n_links": 4, "evil": 1}}, "unknown fields 'evil'"),
        ({"design": {"link_length": 0.1}}, "n_links"),  # a required field missing
        ({"urdf_text": 3}, "plant 'urdf_text' must be a string"),
    ):
        with pytest.raises(SnakePinError, match="trajectory meta plant") as e:
            TrajectoryMeta(plant=plant).rebuild_plant()
        assert fragment in str(e.value)
    plant = _meta()["plant"]
    for environment in ({"type": ["ViscousGround"]}, {"c_t": 1.0}):
        with pytest.raises(SnakePinError, match="an environment record needs a 'type'"):
            TrajectoryMeta(plant=plant, environment=environment).rebuild_plant()


# ---------------------------------------------------------------------------------------
# records read by snake_control (guidance, path) and signals: loaded, refused where used
# ---------------------------------------------------------------------------------------
USED = {
    "guidance_a_string": (
        lambda m: m["controller"].update(guidance="los"),
        "controller 'guidance' must be a JSON object, got str",
    ),
    "spline_samples_infinity": (
        lambda m: m["controller"]["guidance"]["path"].update(samples=float("inf")),
        "samples must be a whole number in [2, 1000], got inf",
    ),
    "spline_samples_zero": (
        lambda m: m["controller"]["guidance"]["path"].update(samples=0),
        "samples must be a whole number in [2, 1000], got 0",
    ),
    "path_direction_text": (
        lambda m: m["controller"].update(guidance={"direction": "north"}),
        "bad path direction 'north'",
    ),
}


@pytest.mark.parametrize("case", sorted(USED))
def test_a_crafted_guidance_record_is_a_named_error_where_it_is_used(case, tmp_path):
    from snake_control.figures import desired_path_xy
    from snake_control.metrics import path_of

    change, fragment = USED[case]
    traj = Trajectory.load(_save(tmp_path / f"{case}.npz", _with_meta(change)))
    for use in (path_of, desired_path_xy):
        with pytest.raises(SnakePinError) as e:
            use(traj)
        assert fragment in str(e.value)


def test_a_nan_theta_ref_is_named_not_finite(tmp_path):
    from snake_pin.viz.timing import _theta_ref_series

    ref = np.full(N_T, 0.5)
    ref[4] = np.nan
    t = np.linspace(0, 1, N_T)
    with pytest.raises(SnakePinError, match=r"theta_ref is not finite at sample 4 \(nan\)"):
        _theta_ref_series(ref, t, t)
    with pytest.raises(SnakePinError, match=r"theta_ref must be .* got shape \(3,\)"):
        _theta_ref_series(ref[:3], t, t)


# ---------------------------------------------------------------------------------------
# through the command line: one line 'snake-pin: error: ...', nothing written
# ---------------------------------------------------------------------------------------
def _show(path: Path, out: Path, capsys) -> tuple[int, list[str], str]:
    code = main(["show", str(path), "--html", str(out)])
    captured = capsys.readouterr()
    return code, captured.err.strip().splitlines(), captured.out


CLI_CASES = {
    "design_a_list": ("dl.npz", lambda d: _with_meta(lambda m: m["plant"].update(design=[1])),
                      "plant 'design' must be a JSON object"),
    "guidance_a_string": ("g.npz", lambda d: _with_meta(USED["guidance_a_string"][0]),
                          "'guidance' must be a JSON object"),
    "spline_samples_infinity": ("s.npz", lambda d: _with_meta(USED["spline_samples_infinity"][0]),
                                "samples must be a whole number"),
    "theta_ref_nan": ("n.npz", lambda d: _arrays(theta_ref=np.full(N_T, np.nan)),
                      "theta_ref is not finite"),
    "x_bool": ("b.npz", lambda d: _arrays(x=np.ones((N_T, 6), bool)), "x must hold real numbers"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(CLI_CASES))
def test_show_reports_a_crafted_file_in_one_line(case, tmp_path, capsys):
    name, make, fragment = CLI_CASES[case]
    path = _save(tmp_path / name, make(tmp_path))
    code, err, out = _show(path, tmp_path / "r.html", capsys)
    assert code == 1 and len(err) == 1 and err[0].startswith("snake-pin: error: "), err
    assert fragment in err[0] and out == ""
    assert not (tmp_path / "r.html").exists()


def test_show_reports_an_encrypted_member_in_one_line(tmp_path, capsys):
    path = _patched(_save(tmp_path / "e.npz", _arrays()), flag_bits=1)
    code, err, _ = _show(path, tmp_path / "r.html", capsys)
    assert code == 1 and len(err) == 1 and "member 't.npy' is encrypted" in err[0]


def _urdf_meta_with_escapes() -> np.ndarray:
    meta = _meta()
    meta["plant"] = {"n_links": 4, "source": ESCAPES, "head": "tip",
                     "urdf_text": snake_pin.urdf_string(snake_pin.PAPER_DESIGN)}  # fmt: skip
    return np.array(json.dumps(meta))


def test_strings_from_the_file_are_printed_escaped(tmp_path, capsys):
    path = _save(tmp_path / "esc.npz", _arrays(meta=_urdf_meta_with_escapes()))
    code, err, out = _show(path, tmp_path / "r.html", capsys)
    assert code == 0, err
    assert "\x1b" not in out and "\x07" not in out and "\u202e" not in out
    assert "\\x1b]0;pwned\\x07\\x1b[2J\\u202eevil" in out
    assert one_line(f"bad {ESCAPES}\nname") == "bad \\x1b]0;pwned\\x07\\x1b[2J\\u202eevil name"
    assert printable("plain text") == "plain text" and printable("a" * 300, 10) == "a" * 10 + "..."


@pytest.mark.slow
def test_the_real_command_escapes_and_fails_in_one_line(tmp_path):
    """The console command in a subprocess (bounded by a timeout): escaped stdout, and a
    crafted file's one error line."""
    good = _save(tmp_path / "esc.npz", _arrays(meta=_urdf_meta_with_escapes()))
    bad = _save(tmp_path / "dl.npz", _with_meta(lambda m: m["plant"].update(design="x")))
    for path, status in ((good, 0), (bad, 1)):
        proc = subprocess.run(
            [sys.executable, "-m", "snake_control.cli", "show", str(path), "--html",
             str(tmp_path / f"{path.stem}.html")],
            capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL, cwd=REPO,
        )  # fmt: skip
        assert proc.returncode == status, proc.stderr
        assert "\x1b" not in proc.stdout + proc.stderr and "Traceback" not in proc.stderr
        if status:
            lines = proc.stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("snake-pin: error: ")
            assert "plant 'design' must be a JSON object" in lines[0]


# ---------------------------------------------------------------------------------------
# issue 21 item 4: a run loaded back, by name
# ---------------------------------------------------------------------------------------
def _named_run() -> Trajectory:
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 2.0, 9)
    x, xdot = rng.normal(size=(9, 6)), rng.normal(size=(9, 6))
    z = rng.normal(size=(9, 2))
    signals = {"theta_ref": rng.normal(size=9), "q_ref": rng.normal(size=(9, 3)),
               "segment": np.arange(9)}  # fmt: skip
    return Trajectory(t, x, xdot, z, state_names=("phi_o", "phi_o_dot"), signals=signals)


def test_x_names_come_from_the_layout():
    names = ("q_1", "q_2", "q_3", "theta_N", "p_x", "p_y")
    assert _named_run().x_names == names
    assert snake_pin.load("paper").layout.names == names
    assert snake_pin.StateLayout(2).names == ("q_1", "theta_N", "p_x", "p_y")


def test_to_dataframe_names_every_column(tmp_path):
    traj = Trajectory.load(_named_run().save(tmp_path / "run.npz"))
    df = traj.to_dataframe()
    assert df.index.name == "t [s]"
    np.testing.assert_allclose(df.index.to_numpy(), traj.t, rtol=0, atol=0)
    expected = {"q_1": traj.x[:, 0], "theta_N": traj.x[:, 3], "p_y": traj.x[:, 5],
                "xdot:q_2": traj.xdot[:, 1], "xdot:theta_N": traj.xdot[:, 3],
                "xdot:p_x": traj.xdot[:, 4], "phi_o": traj.z[:, 0], "phi_o_dot": traj.z[:, 1],
                "theta_ref": traj.theta_ref, "q_ref[0]": traj.q_ref[:, 0],
                "q_ref[2]": traj.q_ref[:, 2], "segment": traj.segment}  # fmt: skip
    for column, values in expected.items():
        np.testing.assert_allclose(df[column].to_numpy(), values, rtol=0, atol=0, err_msg=column)
    assert list(df.columns[:12]) == [*traj.x_names, *(f"xdot:{n}" for n in traj.x_names)]
    assert df.shape == (9, 6 + 6 + 2 + 1 + 3 + 1)
    np.testing.assert_allclose(df[list(traj.x_names)].to_numpy(), _named_run().x, rtol=0, atol=0)


def test_to_dataframe_refuses_two_columns_of_one_name():
    traj = _named_run()
    traj.signals["p_x"] = traj.t
    with pytest.raises(SnakePinError, match="two columns of the trajectory would be named 'p_x'"):
        traj.to_dataframe()


def test_save_refuses_what_load_would_refuse(tmp_path, monkeypatch):
    import snake_pin.trajectory as trajectory

    monkeypatch.setattr(trajectory, "MAX_TRAJECTORY_BYTES", 1000)
    with pytest.raises(SnakePinError, match="cannot be saved"):
        _named_run().save(tmp_path / "big.npz")
    assert not list(tmp_path.iterdir())
