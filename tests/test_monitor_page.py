"""The monitor page in a real browser (Debian's chromium, driven by Selenium): it opens, its picture
updates, a typed command reaches the parser, cancel stops the arm; the delay from a frame made to the
picture shown."""

import shutil
import tempfile
import threading
import time
import urllib.request

import cv2
import numpy as np
import pytest
from conftest import optional_missing, wait_for

from handover_drake.monitor.server import MonitorServer

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"


@pytest.fixture(scope="module")
def browser():
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        optional_missing("selenium is not installed (scripts/setup.sh does it)")

    if not (shutil.which(CHROMIUM) and shutil.which(CHROMEDRIVER)):
        optional_missing(f"no browser here: {CHROMIUM} and {CHROMEDRIVER} (Debian's chromium and chromium-driver; "
                    "scripts/setup.sh installs them when run as root)")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    profile = tempfile.mkdtemp(prefix="handover-chromium-")
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--disable-dev-shm-usage", f"--user-data-dir={profile}"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(30)
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def shown_frame(driver) -> int:
    value = driver.find_element("id", "picture").get_attribute("data-frame")
    return int(value) if value else 0


def jpeg(k: int) -> bytes:
    image = np.zeros((120, 160, 3), np.uint8)
    cv2.putText(image, str(k), (10, 80), cv2.FONT_HERSHEY_SIMPLEX, 2.0, (255, 255, 255), 3)
    return cv2.imencode(".jpg", image)[1].tobytes()


def test_the_page_shows_each_new_picture_and_sends_what_the_person_types_and_clicks(browser):
    heard, cancels = [], []
    server = MonitorServer(on_command=heard.append, on_cancel=lambda: cancels.append(time.perf_counter()))
    stop = threading.Event()

    def camera():                                   # 20 frames a second, as the publisher would
        k = 0
        while not stop.is_set():
            k += 1
            server.publish_frame(jpeg(k), k)
            server.publish_status({"phase": "observe", "command": heard[-1] if heard else ""})
            time.sleep(0.05)

    thread = threading.Thread(target=camera, daemon=True)
    thread.start()
    try:
        browser.get(server.url)
        first = wait_for(lambda: shown_frame(browser))
        time.sleep(1.0)
        later = shown_frame(browser)
        assert later >= first + 10                 # about 20 a second
        box = browser.find_element("id", "command")
        box.send_keys("hand me the mug, I want to hold the handle")
        browser.find_element("id", "send").click()
        wait_for(lambda: heard)
        assert heard == ["hand me the mug, I want to hold the handle"]
        wait_for(lambda: browser.find_element("id", "heard").text == heard[0])
        assert browser.find_element("id", "cancel").is_displayed()
        assert not browser.find_element("id", "confirm").is_displayed()      # no handler: not offered
        browser.find_element("id", "cancel").click()
        wait_for(lambda: cancels)
        wait_for(lambda: len(server.delays_s) > 20)
        assert np.median(server.delays_s) < 0.1
    finally:
        stop.set()
        thread.join()
        server.close()


def test_an_action_without_a_handler_is_refused_and_a_body_too_long_too():
    server = MonitorServer(on_command=lambda text: None)
    try:
        for path, body, code in (("confirm", b"", 404), ("command", b"x" * 5000, 413), ("ack", b"nine", 400)):
            request = urllib.request.Request(server.url + path, data=body, method="POST")
            with pytest.raises(urllib.error.HTTPError) as error:
                urllib.request.urlopen(request, timeout=5)
            assert error.value.code == code
        with urllib.request.urlopen(server.url, timeout=5) as page:
            assert b"EventSource" in page.read()
    finally:
        server.close()


def test_in_the_diagram_the_page_shows_the_wrist_camera_a_typed_command_reaches_the_parser_and_cancel_stops_the_arm(
        browser, default_scenario):
    import dataclasses

    from pydrake.systems.analysis import Simulator
    from skimage import data

    from handover_drake.diagram import build_handover_diagram
    from handover_drake.live import make_live_person
    from handover_drake.scenario import ObjectPlacement
    from handover_drake.systems.stop_switch import CANCELLED

    scenario = dataclasses.replace(default_scenario, objects=[ObjectPlacement("banana", xy=[0.0, 0.0])]).validate()
    person = make_live_person(scenario, frames=[data.astronaut()] * 900)
    server = MonitorServer(on_command=person.command.say, on_cancel=lambda: person.stop.request(CANCELLED))
    handover = build_handover_diagram(scenario, person=person, monitor=server)
    simulator = Simulator(handover.diagram)
    context = simulator.get_mutable_context()

    def step():
        simulator.AdvanceTo(context.get_time() + 0.05)

    def sub(system):
        return system.GetMyContextFromRoot(context)

    try:
        simulator.Initialize()
        browser.get(server.url)
        first = wait_for(lambda: shown_frame(browser), step=step)
        wait_for(lambda: shown_frame(browser) >= first + 5, step=step)          # the picture updates
        picture = browser.find_element("id", "picture")
        assert picture.get_attribute("naturalWidth") == "640"                   # the wrist camera's, captioned
        browser.find_element("id", "command").send_keys("hand me the banana")
        browser.find_element("id", "send").click()
        wait_for(lambda: handover.parser.GetOutputPort("command").Eval(sub(handover.parser)).object == "banana",
                 step=step)
        wait_for(lambda: handover.supervisor.state(sub(handover.supervisor)).phase == "approach", timeout_s=60.0,
                 step=step)
        wait_for(lambda: browser.find_element("id", "phase").text == "approach", step=step)
        assert browser.find_element("id", "object").text == "banana"
        browser.find_element("id", "cancel").click()
        wait_for(lambda: handover.supervisor.state(sub(handover.supervisor)).phase == "failed", step=step)
        assert handover.supervisor.state(sub(handover.supervisor)).reason == "stopped: cancelled by the person"
        wait_for(lambda: browser.find_element("id", "phase").text == "failed", step=step)
    finally:
        person.gaze.close()
        server.close()


class PictureSink:
    def __init__(self):
        self.pictures = []

    def publish_frame(self, jpeg_bytes, frame, info):
        self.pictures.append(cv2.imdecode(np.frombuffer(jpeg_bytes, np.uint8), cv2.IMREAD_COLOR))

    def publish_status(self, status):
        pass


def test_the_monitor_renders_the_wrist_camera_again_only_once_a_body_has_moved(default_scenario):
    # While the robot waits at the observation pose for the person's words, the camera's picture is the one it
    # had; once the arm moves, every picture is rendered anew.
    from pydrake.systems.analysis import Simulator

    from handover_drake.diagram import build_handover_diagram

    sink = PictureSink()
    handover = build_handover_diagram(default_scenario, monitor=sink)
    publisher = handover.diagram.GetSubsystemByName("monitor_publisher")
    simulator = Simulator(handover.diagram)
    context = simulator.get_context()
    simulator.AdvanceTo(1.0)                                          # the person looks, then speaks
    assert handover.supervisor.state(handover.supervisor.GetMyContextFromRoot(context)).phase == "observe"
    assert len(sink.pictures) == 11 and publisher.renders <= 2
    waiting = publisher.renders
    while handover.supervisor.state(handover.supervisor.GetMyContextFromRoot(context)).phase == "observe":
        simulator.AdvanceTo(context.get_time() + 0.1)
    simulator.AdvanceTo(context.get_time() + 1.0)                     # the arm on its way to the object
    assert publisher.renders - waiting >= 9
    moved = np.abs(sink.pictures[-1].astype(int) - sink.pictures[len(sink.pictures) - 11].astype(int)).mean()
    assert moved > 5.0                                                # the picture turned with the arm


def test_many_dots_mark_each_point_inside_the_picture_and_nothing_far_from_them():
    # A hand's cloud is thousands of points, stamped at once: each inside point's pixel and its disc take the
    # colour, the picture elsewhere is untouched, points outside it or not finite are skipped.
    from handover_drake.images import FEW_POINTS, _draw_points

    rng = np.random.default_rng(3)
    pixels = np.vstack([rng.uniform([-50, -50], [690, 530], (4000, 2)), [[np.nan, 10.0], [np.inf, 5.0]]])
    image = np.zeros((480, 640, 3), np.uint8)
    _draw_points(image, pixels, (255, 150, 40), 1)
    uv = np.round(pixels[:4000]).astype(int)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < 640) & (uv[:, 1] >= 0) & (uv[:, 1] < 480)
    assert inside.sum() > 2500
    for du, dv in ((0, 0), (1, 0), (0, -1), (1, 1)):           # radius 1: the point and its 8 neighbours
        u, v = uv[inside, 0] + du, uv[inside, 1] + dv
        keep = (u >= 0) & (u < 640) & (v >= 0) & (v < 480)
        assert (image[v[keep], u[keep]] == (255, 150, 40)).all()
    painted = image.any(axis=2)
    near = np.zeros((480, 640), bool)
    near[uv[inside, 1], uv[inside, 0]] = True
    near = cv2.dilate(near.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert not (painted & ~near).any() and painted.sum() == near.sum()
    few = np.zeros((40, 40, 3), np.uint8)                      # a few: anti-aliased circles, 4 px
    _draw_points(few, np.array([[20.0, 20.0], [100.0, 5.0]]), (255, 255, 0), 4)
    assert FEW_POINTS >= 2 and (few[20, 20] == (255, 255, 0)).all() and few[20, 26].max() == 0 and few[20, 23].any()
