"""The sealed test seeds: drawn once, from a committed rule, before the designs they will score.

The issues after the MEKF's simplification (a ship that manoeuvres, switch-on at sea, faults in
real records, a real sensor's datasheet errors) each score their targets on test seeds.  So that
no choice of theirs can be made on those seeds, they were drawn here, once, before any of that
work began: seed ``i`` of a study is the first eight bytes of the SHA-256 of
``f"{PHRASE}|{study}|{i}"``, big-endian, shifted right by one bit (a non-negative 63-bit
integer, :func:`draw`), and :data:`SEALED` holds them as drawn.  ``tests/test_sealed.py``
checks that the rule still gives the table, that every seed is at least :data:`FLOOR` (every
seed the project had read when they were drawn is far below it) and that no other file of
the repository names one.

How they are to be used: each study tunes on training seeds of its own and freezes its design;
it then scores every seed of its row once, for every case, and reports what it finds, a target
missed included.  A seed that has been scored is spent: a later change of that design is
scored on seeds drawn anew by the same rule under another study name, never on these again.
"""
from __future__ import annotations

import hashlib

__all__ = ["PHRASE", "STUDIES", "N_SEEDS", "FLOOR", "SEALED", "draw"]

PHRASE = "shipekf sealed test seeds, drawn on 2026-12-25 before the manoeuvre, switch-on, fault and datasheet work"
"""The committed phrase the seeds are drawn from."""
STUDIES = ("manoeuvres", "switch-on", "faults", "datasheet")
"""The studies that will score on sealed seeds, one row of :data:`SEALED` each."""
N_SEEDS = 24
"""The number of seeds per study, at least 20, so that every case of a study has as many runs."""
FLOOR = 2**32
"""Every sealed seed is at least this; the seeds the project had read were all below 10**5."""


def draw(study: str, n: int = N_SEEDS) -> tuple[int, ...]:
    """The first ``n`` seeds of ``study`` by the rule of the module docstring."""
    if not isinstance(study, str) or not study:
        raise ValueError(f"study = {study!r} must be a non-empty name")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 10_000:
        raise ValueError(f"n = {n!r} must be a whole number in [1, 10000]")
    return tuple(int.from_bytes(hashlib.sha256(f"{PHRASE}|{study}|{i}".encode()).digest()[:8], "big") >> 1
                 for i in range(n))


SEALED = {
    "manoeuvres": (
        2598970479954360570, 8920169491691054550, 7915076622586994468, 6237569807372331887, 5595307161052755874,
        4910344759822881350, 8106332216917525933, 8149673754193644059, 7362479135230160204, 6259911628234045749,
        4687402994907834805, 8221277039377083355, 1118787565301111130, 793866361141171050, 609903575731666062,
        8269575736348293740, 502885435581454661, 1176594986692894184, 5807799197156493407, 5414576883140839094,
        5348365997009049927, 1514249525154712179, 3742996101121305372, 163747091620071937
    ),
    "switch-on": (
        6092822486548454290, 1399180820854791797, 5272784804719577320, 8230296148805239282, 4044209639092482471,
        7174020537213194988, 5052220551536875838, 763952712107838300, 5110036469029124108, 72949789325845212,
        4362609925611827988, 4890907134997431286, 6518471645263387801, 3560569620642571821, 5306265418572838823,
        1512165627063943520, 7360357668532931531, 4899108838183739870, 2569323749780688101, 6131884425672018463,
        832756705491537037, 5459185019528588074, 2426690026552940839, 1898309065932750568
    ),
    "faults": (
        397716931876399276, 1329012906229015728, 6284856314987735183, 69555391790297730, 703855799199223526,
        3643033306235093687, 1950578568413640690, 8134944903413138396, 6438975846169557015, 1895320410411759672,
        1301858207075398904, 3891123111659725630, 5059618070482193030, 8388375381440843606, 3482677492027176086,
        8208870923102075224, 9112849202429705373, 973295755763217162, 2417719359636559515, 2053420308136911002,
        234916143764902802, 400519608165948570, 8544438049171221723, 7128092579810090017
    ),
    "datasheet": (
        4992635549996054905, 5629142224235939974, 6478254020596762451, 4167326072689668161, 2449106750684436992,
        4794419852516367843, 8107046003142215297, 2870815317065659947, 3373358199631684726, 1093531898408492113,
        7838844099270298269, 8727719762069822950, 8025439116242992965, 3268402891251399039, 5068125915340388247,
        1494254082603640432, 2164927566842167315, 8666699647008912526, 692424971266764465, 5443145370872042713,
        6950881835308714390, 8352179243634314830, 4478363635662882021, 4556846017488392784
    ),
}
"""The sealed seeds, study by study, as :func:`draw` gave them."""
