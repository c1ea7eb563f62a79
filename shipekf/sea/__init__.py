"""The sea and the hull: the Beaufort scale (:mod:`~shipekf.sea.beaufort`), JONSWAP spectra and
random wave synthesis (:mod:`~shipekf.sea.waves`), the ship's response (:mod:`~shipekf.sea.ship`) and its manoeuvres
(:mod:`~shipekf.sea.manoeuvre`).
"""
