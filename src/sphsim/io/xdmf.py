"""The XDMF sidecar ``result.xdmf``: a temporal collection of Polyvertex grids, one a frame,
that names the frame files' datasets directly (``frames/NNNNNN.h5:/position``), so that
ParaView (Xdmf3 reader) opens the series.
"""
from __future__ import annotations

from xml.sax.saxutils import quoteattr

from .files import FRAMES_DIR, _frame_name


def _xdmf_item(file: str, name: str, dims: tuple, number: str, precision: int) -> str:
    dims_s = " ".join(str(d) for d in dims)
    return (f'<DataItem Dimensions="{dims_s}" NumberType="{number}" '
            f'Precision="{precision}" Format="HDF">{file}:/{name}</DataItem>')


def _xdmf_grid(i: int, time: float, n: int, dim: int) -> str:
    file = f"{FRAMES_DIR}/{_frame_name(i)}.h5"
    geometry = "XY" if dim == 2 else "XYZ"
    lines = [f'      <Grid Name="frame_{_frame_name(i)}" GridType="Uniform">',
             f'        <Time Value="{time!r}"/>',
             f'        <Topology TopologyType="Polyvertex" NumberOfElements="{n}" '
             f'NodesPerElement="1"/>',
             f'        <Geometry GeometryType="{geometry}">',
             f'          {_xdmf_item(file, "position", (n, dim), "Float", 8)}',
             '        </Geometry>',
             '        <Attribute Name="velocity" AttributeType="Vector" Center="Node">',
             f'          {_xdmf_item(file, "velocity", (n, dim), "Float", 8)}',
             '        </Attribute>']
    for name in ("density", "pressure", "mass"):
        lines += [f'        <Attribute Name="{name}" AttributeType="Scalar" Center="Node">',
                  f'          {_xdmf_item(file, name, (n,), "Float", 8)}',
                  '        </Attribute>']
    lines += ['        <Attribute Name="kind" AttributeType="Scalar" Center="Node">',
              f'          {_xdmf_item(file, "kind", (n,), "Char", 1)}',
              '        </Attribute>',
              '      </Grid>']
    return "\n".join(lines)


def _xdmf_document(grids: list[str], case: str) -> str:
    head = ['<?xml version="1.0" ?>',
            '<Xdmf Version="3.0">',
            '  <Domain>',
            f'    <Grid Name={quoteattr(case)} GridType="Collection" '
            'CollectionType="Temporal">']
    tail = ['    </Grid>', '  </Domain>', '</Xdmf>', '']
    return "\n".join(head + grids + tail)

