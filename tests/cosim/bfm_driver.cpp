// Drives the rendered C++ converter models (fbagen_bfm.h) with the scripts of
// tests/cosim/bfm_scripts.py, read from stdin: "S name" starts a scenario (fresh models),
// "A cnv sck" / "D sync_n sclk sdin ldac_n clr_n reset_n" is one cycle of pins, "E" ends it
// and prints "R name <the ProtocolError's message, or OK>". parts.h (written by the test)
// defines kAdc, kDac and kClockHz.
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "fbagen_bfm.h"
#include "parts.h"

int main() {
    std::string line, name, error;
    std::unique_ptr<fbagen::Ad4003Model> adc;
    std::unique_ptr<fbagen::Ad5791Model> dac;
    while (std::getline(std::cin, line)) {
        std::istringstream in(line);
        char tag;
        in >> tag;
        if (tag == 'S') {
            in >> name;
            adc.reset(new fbagen::Ad4003Model(kAdc, kClockHz, [](int64_t) { return 0; }));
            dac.reset(new fbagen::Ad5791Model(kDac, kClockHz));
            error.clear();
        } else if (tag == 'E') {
            std::cout << "R " << name << " " << (error.empty() ? "OK" : error) << "\n";
        } else if (!error.empty()) {
            continue;                            // the first violation is the scenario's
        } else {
            try {
                if (tag == 'A') {
                    int cnv, sck;
                    in >> cnv >> sck;
                    adc->step(cnv, sck);
                } else {
                    int s, k, d, l, c, r;
                    in >> s >> k >> d >> l >> c >> r;
                    dac->step(s, k, d, l, c, r);
                }
            } catch (const fbagen::ProtocolError& e) {
                error = e.what();
            }
        }
    }
    return 0;
}
