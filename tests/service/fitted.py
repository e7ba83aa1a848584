"""A fitted model's ŷ from its stored coefficient records, for tests that check figures
against the model: terms ``A``, ``A:B``, ``A^2``, and treatment-coded ``Block[…]`` terms
averaged over the blocks."""


def polynomial(coefficients: list[dict], coded_values: dict):
    """ŷ at ``coded_values`` (numbers or arrays by factor name), for the average block."""
    blocks = [c["estimate"] for c in coefficients if c["term"].startswith("Block[")]
    total = sum(blocks) / (len(blocks) + 1) if blocks else 0.0
    for c in coefficients:
        if c["term"].startswith("Block["):
            continue
        value = c["estimate"]
        if c["term"] != "Intercept":
            for piece in c["term"].split(":"):
                name, _, power = piece.partition("^")
                value = value * coded_values[name] ** int(power or 1)
        total = total + value
    return total
