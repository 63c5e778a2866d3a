from conftest import ROOT

from vsynth.phones import CMUDICT_PHONES, PHONES, normalise_phone, read_phone_table


def test_phone_table_matches_package():
    table = read_phone_table(ROOT / "conf" / "phones.txt")
    assert list(table) == list(PHONES)
    assert list(table.values()) == list(range(41))
    assert len(CMUDICT_PHONES) == 39 and {"sil", "sp"} <= set(table)


def test_normalise_strips_stress_and_case():
    assert normalise_phone("AH0") == "ah"
    assert normalise_phone("ZH") == "zh"
    assert normalise_phone("sil") == "sil"
    for bad in ("AX", "sh3", ""):
        try:
            normalise_phone(bad)
        except ValueError as e:
            assert "41-symbol" in str(e)
        else:
            raise AssertionError(f"{bad!r} accepted")
