// Test oracle: runs pieces of the official meteor-1.5.jar on lines read from stdin, one
// answer line per input line, so that tests can compare our METEOR with the jar's piece
// by piece. Written for capeval's tests; it only calls the jar's public classes.
//
//   java -cp meteor-1.5.jar MeteorOracle.java stem   < words      (one stem per word)
//   java -cp meteor-1.5.jar MeteorOracle.java norm   < lines      (-norm of English)
import java.io.BufferedReader;
import java.io.BufferedWriter;
import java.io.InputStreamReader;
import java.io.OutputStreamWriter;
import java.nio.charset.StandardCharsets;

import edu.cmu.meteor.aligner.SnowballStemmerWrapper;
import edu.cmu.meteor.util.Constants;
import edu.cmu.meteor.util.Normalizer;
import org.tartarus.snowball.ext.englishStemmer;

public class MeteorOracle {
    public static void main(String[] args) throws Exception {
        BufferedReader in = new BufferedReader(new InputStreamReader(System.in, StandardCharsets.UTF_8));
        BufferedWriter out = new BufferedWriter(new OutputStreamWriter(System.out, StandardCharsets.UTF_8));
        SnowballStemmerWrapper stemmer = new SnowballStemmerWrapper(new englishStemmer());
        String mode = args[0];
        String line;
        while ((line = in.readLine()) != null) {
            if (mode.equals("stem")) {
                out.write(stemmer.stem(line));
            } else if (mode.equals("norm")) {
                out.write(Normalizer.normalizeLine(line, Constants.LANG_EN, true));
            } else {
                throw new IllegalArgumentException("unknown mode " + mode);
            }
            out.write('\n');
        }
        out.flush();
    }
}
