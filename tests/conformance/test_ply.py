"""3DGS PLY maps against plyfile (the reference Python PLY reader): a file in the layout 3DGS
writes (with f_rest, normals, no intensity) is read by `isotherm map-convert`, and the file
isotherm writes back loads in plyfile with the standard properties and the same values."""
import numpy as np
from plyfile import PlyData, PlyElement

from conftest import isotherm

SH_C0 = 0.28209479177387814
STANDARD = ["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2", "opacity",
            "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]


def test_foreign_3dgs_file_converts_and_reads_back(tmp_path):
    rng = np.random.default_rng(0)
    n = 257
    names = STANDARD[:9] + [f"f_rest_{i}" for i in range(45)] + STANDARD[9:]
    data = np.zeros(n, dtype=[(name, "f4") for name in names])
    for name in names:
        data[name] = rng.normal(0, 1, n).astype("f4")
    grey = rng.uniform(0, 1, n)
    for k in range(3):
        data[f"f_dc_{k}"] = ((grey - 0.5) / SH_C0).astype("f4")
    src, out = tmp_path / "in.ply", tmp_path / "out.ply"
    PlyData([PlyElement.describe(data, "vertex")], byte_order="<").write(str(src))
    assert "257 Gaussians" in isotherm("map-convert", src, out)
    ply = PlyData.read(str(out))
    v = ply["vertex"]
    assert [p.name for p in v.properties] == STANDARD + ["intensity"]
    assert len(v.data) == n
    for name in ["x", "y", "z", "opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]:
        np.testing.assert_array_equal(v[name], data[name], err_msg=name)
    np.testing.assert_allclose(v["intensity"], grey, atol=1e-6)
    np.testing.assert_allclose(v["f_dc_1"], data["f_dc_1"], atol=1e-5)
    assert np.all(v["nx"] == 0)
    # Our own file converts to itself byte for byte.
    again = tmp_path / "again.ply"
    isotherm("map-convert", out, again)
    assert again.read_bytes() == out.read_bytes()
    assert "257 Gaussians" in isotherm("map-info", out)
