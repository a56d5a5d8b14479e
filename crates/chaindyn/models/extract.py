"""Write chaindyn's robot descriptions from published figures.

Reads a published URDF and writes a plain description with its kinematic and inertial figures
only (no meshes, no visuals, no xacro residue), in chaindyn's own layout. See README.md in
this folder for the sources and their licences.

    python models/extract.py SOURCE.urdf OUT.urdf "title" "source note"
"""
import sys
import xml.etree.ElementTree as ET


def attrs(el, keys):
    return " ".join(f'{k}="{el.get(k)}"' for k in keys if el is not None and el.get(k) is not None)


def main(src, out, title, note):
    root = ET.parse(src).getroot()
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- chaindyn model: {title}. -->",
        f"<!-- Kinematic and inertial figures from {note}; see models/README.md. -->",
        f'<robot name="{root.get("name")}">',
    ]
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            lines.append(f'  <link name="{link.get("name")}"/>')
            continue
        origin = attrs(inertial.find("origin"), ["xyz", "rpy"]) or 'xyz="0 0 0"'
        lines += [
            f'  <link name="{link.get("name")}">',
            "    <inertial>",
            f"      <origin {origin}/>",
            f'      <mass value="{inertial.find("mass").get("value")}"/>',
            f'      <inertia {attrs(inertial.find("inertia"), ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"])}/>',
            "    </inertial>",
            "  </link>",
        ]
    for j in root.findall("joint"):
        body = [
            f'    <parent link="{j.find("parent").get("link")}"/>',
            f'    <child link="{j.find("child").get("link")}"/>',
        ]
        if j.find("origin") is not None:
            body.append(f'    <origin {attrs(j.find("origin"), ["xyz", "rpy"])}/>')
        if j.find("axis") is not None:
            body.append(f'    <axis {attrs(j.find("axis"), ["xyz"])}/>')
        if j.find("limit") is not None:
            body.append(f'    <limit {attrs(j.find("limit"), ["lower", "upper", "effort", "velocity"])}/>')
        if j.find("dynamics") is not None:
            body.append(f'    <dynamics {attrs(j.find("dynamics"), ["damping", "friction"])}/>')
        if j.find("mimic") is not None:
            body.append(f'    <mimic {attrs(j.find("mimic"), ["joint", "multiplier", "offset"])}/>')
        lines += [f'  <joint name="{j.get("name")}" type="{j.get("type")}">', *body, "  </joint>"]
    lines.append("</robot>")
    open(out, "w").write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main(*sys.argv[1:5])
