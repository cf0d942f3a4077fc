"""``afe-lab serve`` with several lab processes behind one URL (:mod:`afe_lab.server.multi`)
and the command's checks of ``--processes``."""

from __future__ import annotations

import re
import socket

import pytest

from lab_clients import client_thread
from waiting import wait_until


def test_several_lab_processes_share_one_url_and_stop_cleanly() -> None:
    """afe-lab serve on a multi-core machine: a front on the lab's port redirects every
    page load to the lab process with the fewest students; each student's websocket
    then reaches that process; stopping ends every process."""
    import urllib.request

    from afe_lab.server.multi import MultiLab

    multi = MultiLab(port=0, processes=2).start()
    procs = [w.process for w in multi.workers]
    try:
        assert len(set(multi.ports)) == 2 and multi.port not in multi.ports
        assert multi.fast_paths is not None  # a lab process's, logged by afe-lab serve

        class NoRedirect(urllib.request.HTTPRedirectHandler):
            def redirect_request(self, *args, **kwargs):
                return None

        opener = urllib.request.build_opener(NoRedirect)
        with pytest.raises(urllib.error.HTTPError) as info:
            opener.open(f"{multi.url}/?lesson=x")
        assert info.value.code == 302
        location = info.value.headers["Location"]
        assert re.fullmatch(r"http://127\.0\.0\.1:(\d+)/\?lesson=x", location)
        assert int(location.split(":")[2].split("/")[0]) in multi.ports
        # a page load follows the redirect to a lab that serves viser's client
        with urllib.request.urlopen(multi.url) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
        outs: list[dict] = [{}, {}]
        threads = [client_thread(multi.url, 8.0, o) for o in outs]
        assert wait_until(lambda: sorted(multi.client_counts()) == [1, 1], 30.0), \
            multi.client_counts()  # one student in each process
        for th in threads:
            th.join(15.0)
        assert all(o.get("plot_updates", 0) > 0 for o in outs), outs
        assert wait_until(lambda: multi.client_counts() == [0, 0], 15.0)
        # a lab process that dies gets no more students; the other one takes them
        multi.workers[0].process.kill()
        multi.workers[0].process.join(10.0)
        for _ in range(2):
            with pytest.raises(urllib.error.HTTPError) as info:
                opener.open(multi.url)
            assert info.value.headers["Location"] == f"http://127.0.0.1:{multi.ports[1]}/"
    finally:
        multi.stop()
    assert not any(p.is_alive() for p in procs)
    with pytest.raises(OSError), socket.create_connection(("127.0.0.1", multi.port), 1.0):
        pass


def test_serve_refuses_processes_that_make_no_sense() -> None:
    from afe_lab.errors import ConfigError
    from afe_lab.server.launch import serve

    with pytest.raises(ConfigError, match="processes"):
        serve(processes=0)
    with pytest.raises(ConfigError, match="--shared"):
        serve(shared=True, processes=2)
