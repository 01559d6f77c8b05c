"""v2c_translator: SIM-V2C dataset, CNN features, seq2seq translator, COCO evaluation, translator node, video publisher, bag tools."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "v2c_translator"
ROS_EXECUTABLES = ["translator", "video_publisher"]
"""Names for `ros2 run v2c_translator <name>`: shell hand-offs in ros_exec/ to the console scripts."""
MODEL = Path("..") / "models" / "translator"
"""The committed model (repository root's models/), installed as share/v2c_translator/models/translator."""
MODEL_FILES = sorted(str(f) for f in MODEL.glob("*") if f.is_file())

setup(
    name=PACKAGE,
    version="0.1.0",
    description="SIM-V2C dataset, CNN features, seq2seq translator, COCO evaluation, translator node, video publisher, bag tools",
    packages=find_packages(exclude=["test", "test.*"]),
    include_package_data=True,
    package_data={PACKAGE: ["**/*.xml", "**/*.json", "**/*.urdf", "**/*.md", "**/*.obj", "**/*.png"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"lib/{PACKAGE}", [f"ros_exec/{e}" for e in ROS_EXECUTABLES]),
        *([(f"share/{PACKAGE}/models/translator", MODEL_FILES)] if MODEL_FILES else []),
    ],
    zip_safe=False,
    entry_points={
        "console_scripts": [
            "v2c-translator = v2c_translator.node:main",
            "v2c-video-publisher = v2c_translator.video_publisher:main",
            "v2c-bag = v2c_translator.bag:main",
            "v2c-features = v2c_translator.features:main",
            "v2c-train = v2c_translator.train:main",
            "v2c-ensemble = v2c_translator.train:ensemble_main",
            "v2c-hand-tune = v2c_translator.hand_tune:main",
            "v2c-translate = v2c_translator.translate_cli:main",
            "v2c-dataset = v2c_translator.dataset.cli:main",
        ]
    },
)
