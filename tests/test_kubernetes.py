"""deploy/kubernetes/: every manifest and every rendered overlay against the Kubernetes schema
(kubernetes-validate's, offline), and against what the image and the CLI are: the image name
`make demo-containers` builds, the port the Dockerfile exposes and the CLI listens on, flags the
CLI takes, one robot count for the fleet and the world."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import kubernetes_validate
import pytest
import yaml

from deploy.kube import KUBE, OVERLAYS, for_podman, of_kind, rendered_overlays, secrets_as_host_paths
from quietswarm.cli import build_parser
from quietswarm.commands.run import DEFAULT_PORT
from robot_agent.cli import DEFAULT_ENDPOINT
from tests.helpers import ROOT

K8S_VERSION = "1.30"    # the oldest Kubernetes these manifests are for; strict: no unknown field
MANIFESTS = sorted(p for p in KUBE.rglob("*.yaml") if p.name != "kustomization.yaml")


@pytest.fixture(scope="module")
def overlays() -> dict[str, list[dict]]:
    return rendered_overlays()


def _image_and_port() -> tuple[str, int]:
    demo = (ROOT / "deploy" / "containers-demo.sh").read_text()
    image = re.search(r"^IMAGE=\$\{IMAGE:-([^}]+)\}", demo, re.M).group(1)
    exposed = re.search(r"^EXPOSE (\d+)$", (ROOT / "deploy" / "Dockerfile").read_text(), re.M).group(1)
    return image, int(exposed)


def _containers(objects: list[dict]) -> list[dict]:
    out = []
    for o in objects:
        spec = o["spec"] if o["kind"] == "Pod" else o.get("spec", {}).get("template", {}).get("spec")
        out += (spec or {}).get("containers", [])
    return out


def _validate(obj: dict) -> None:
    kubernetes_validate.validate(obj, K8S_VERSION, strict=True)


@pytest.mark.parametrize("path", MANIFESTS, ids=lambda p: str(p.relative_to(KUBE)))
def test_every_manifest_file_is_valid_kubernetes(path):
    docs = [d for d in yaml.safe_load_all(path.read_text()) if d]
    assert docs
    for doc in docs:
        _validate(doc)


@pytest.mark.parametrize("overlay", OVERLAYS)
def test_every_rendered_overlay_is_valid_kubernetes(overlays, overlay):
    objects = overlays[overlay]
    assert {o["kind"] for o in objects} >= {"Job", "Service", "Deployment", "PersistentVolumeClaim",
                                           "NetworkPolicy"}
    for obj in objects:
        _validate(obj)
    for pod in for_podman(objects):     # the test-only rendering too
        _validate(pod)


@pytest.mark.parametrize("overlay", OVERLAYS)
def test_the_overlays_name_the_image_port_and_flags_of_the_image_and_the_cli(overlays, overlay):
    objects = overlays[overlay]
    image, port = _image_and_port()
    assert port == DEFAULT_PORT == int(DEFAULT_ENDPOINT.rsplit(":", 1)[1])
    parser = build_parser()
    for container in _containers(objects):
        assert container["image"] == image
        # the entry point is `swarm`: the arguments must parse as a swarm command line
        assert parser.parse_args(container["args"]).command == container["name"]
    world = of_kind(objects, "Job", "world")[0]["spec"]["template"]["spec"]["containers"][0]
    robot = of_kind(objects, "Deployment", "robot")[0]["spec"]["template"]["spec"]["containers"][0]
    proto = "tls" if overlay == "locked" else "tcp"
    assert world["args"][world["args"].index("--listen") + 1] == f"{proto}/0.0.0.0:{port}"
    assert [p["containerPort"] for p in world["ports"]] == [port]
    assert robot["args"][robot["args"].index("--connect") + 1] == f"{proto}/world:{port}"
    assert "--fleet" in robot["args"]
    scenario = world["args"][1]
    assert (ROOT / scenario).is_file()      # the Dockerfile copies scenarios/ into the image's workdir
    service = of_kind(objects, "Service", "world")[0]
    assert [(p["port"], p["targetPort"]) for p in service["spec"]["ports"]] == [(port, "zenoh")]
    assert world["ports"][0]["name"] == "zenoh"
    policies = of_kind(objects, "NetworkPolicy")
    robot_to_world = of_kind(policies, "NetworkPolicy", "robot")[0]["spec"]["egress"][0]["ports"]
    world_in = of_kind(policies, "NetworkPolicy", "world")[0]["spec"]["ingress"][0]["ports"]
    assert robot_to_world == world_in == [{"port": port, "protocol": "TCP"}]


@pytest.mark.parametrize("overlay", OVERLAYS)
def test_one_robot_count_sets_the_fleet_and_the_worlds_slots(overlays, overlay):
    objects = overlays[overlay]
    replicas = of_kind(objects, "Deployment", "robot")[0]["spec"]["replicas"]
    args = of_kind(objects, "Job", "world")[0]["spec"]["template"]["spec"]["containers"][0]["args"]
    assert args[args.index("--robots") + 1] == str(replicas)
    base = yaml.safe_load((KUBE / "base" / "kustomization.yaml").read_text())
    assert base["replicas"] == [{"name": "robot", "count": replicas}]


def test_the_locked_overlay_mounts_the_worlds_material_and_robot_json5_alone_read_only(overlays):
    objects = overlays["locked"]
    secrets = {s["metadata"]["name"].rsplit("-", 1)[0]: s for s in of_kind(objects, "Secret")}
    assert set(secrets["robot-material"]["data"]) == {"robot.json5"}
    assert "ca.key" not in secrets["world-material"]["data"]
    assert {"ca.pem", "world.pem", "world.key", "robot.json5"} <= set(secrets["world-material"]["data"])
    for kind, name, secret in (("Job", "world", "world-material"), ("Deployment", "robot", "robot-material")):
        spec = of_kind(objects, kind, name)[0]["spec"]["template"]["spec"]
        volume = [v for v in spec["volumes"] if "secret" in v][0]
        assert volume["secret"]["secretName"] == secrets[secret]["metadata"]["name"]
        mount = [m for m in spec["containers"][0]["volumeMounts"] if m["name"] == volume["name"]][0]
        assert mount["readOnly"] is True
        args = spec["containers"][0]["args"]
        assert args[args.index("--secure") + 1] == mount["mountPath"]
    assert not of_kind(overlays["open"], "Secret")


def test_every_container_has_cpu_and_memory_requests_and_limits(overlays):
    for name, objects in overlays.items():
        for container in _containers(objects):
            for bound in ("requests", "limits"):
                assert set(container["resources"][bound]) == {"cpu", "memory"}, (name, container["name"])


def test_the_podman_rendering_plays_the_worlds_job_as_its_pod_and_drops_what_podman_skips(overlays):
    objects = overlays["open"]
    played = for_podman(objects)
    assert {o["kind"] for o in played} == {"Pod", "Deployment", "PersistentVolumeClaim"}
    pod = of_kind(played, "Pod", "world")[0]
    job = of_kind(objects, "Job", "world")[0]
    assert pod["spec"]["restartPolicy"] == "Never"
    args = pod["spec"]["containers"][0]["args"]
    assert args[args.index("--record") + 1] == "/runs/world.qsrec"      # $(POD_NAME), expanded
    args[args.index("--record") + 1] = "/runs/$(POD_NAME).qsrec"
    assert pod["spec"] == job["spec"]["template"]["spec"]
    assert pod["metadata"]["labels"]["app.kubernetes.io/component"] == "world"
    assert of_kind(played, "Deployment", "robot") == of_kind(objects, "Deployment", "robot")


def test_the_docs_commands_name_existing_overlays():
    text = (ROOT / "docs" / "deploy.md").read_text()
    applied = re.findall(r"kubectl apply -k (\S+)", text)
    assert applied
    for path in applied:
        assert (ROOT / shlex.split(path)[0] / "kustomization.yaml").is_file(), path
    assert Path(KUBE / "tools" / "record-reader.yaml").is_file()


def test_for_podman_the_secrets_files_are_mounted_read_only_from_a_folder(overlays, tmp_path):
    objects = for_podman(overlays["locked"])
    played = secrets_as_host_paths(objects, tmp_path)
    assert not of_kind(played, "Secret")
    robot = of_kind(played, "Deployment", "robot")[0]["spec"]["template"]["spec"]
    folder = Path(robot["volumes"][0]["hostPath"]["path"])
    assert [p.name for p in folder.iterdir()] == ["robot.json5"]
    assert (folder / "robot.json5").stat().st_mode & 0o777 == 0o400
    secret = of_kind(objects, "Secret", folder.name)[0]
    import base64
    assert (folder / "robot.json5").read_bytes() == base64.b64decode(secret["data"]["robot.json5"])
    assert robot["containers"][0]["volumeMounts"][0]["readOnly"] is True
    for obj in played:
        _validate(obj)
