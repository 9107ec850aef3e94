"""Write docs/scene-format.md from the scene models' field docstrings.

    python docs/make_scene_reference.py
"""

from pathlib import Path

from springmesh.scene import reference_markdown

if __name__ == "__main__":
    path = Path(__file__).with_name("scene-format.md")
    path.write_text(reference_markdown() + "\n")
    print(f"wrote {path}")
